#include "calibench/calib_anything/edge_refine.hpp"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "calibench/calib_anything/search.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/parallel.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/scan_rings.hpp"

namespace calibench::calib_anything {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Mean of the field at the projections of `pts`; `n` gets the count in the image.
double field_mean(const EdgeFrame& f, const std::vector<Eigen::Vector3f>& pts,
                  const Eigen::Matrix3f& R, const Eigen::Vector3f& t, std::size_t& n) {
  double sum = 0.0;
  n = 0;
  const int w = f.field.cols, h = f.field.rows;
  for (const Eigen::Vector3f& p : pts) {
    const Eigen::Vector3d c = (R * p + t).cast<double>();
    Eigen::Vector2d uv;
    if (!f.camera.project(c, uv, 0.5)) continue;
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    if (u < 0 || v < 0 || u >= w || v >= h) continue;
    sum += f.field.at<float>(v, u);
    ++n;
  }
  return n > 0 ? sum / static_cast<double>(n) : 0.0;
}

}  // namespace

EdgeFrame make_edge_frame(const Frame& frame, const EdgeRefineSettings& s) {
  if (frame.image.empty() || frame.image.depth() != CV_8U ||
      (frame.image.channels() != 3 && frame.image.channels() != 1))
    throw Error("calib-anything edge refinement: frame " + frame.id +
                ": the image must be 8-bit BGR or grey");
  EdgeFrame f;
  f.camera = frame.camera;
  cv::Mat grey;
  if (frame.image.channels() == 3)
    cv::cvtColor(frame.image, grey, cv::COLOR_BGR2GRAY);
  else
    grey = frame.image;
  if (s.blur_px > 0) cv::GaussianBlur(grey, grey, cv::Size(0, 0), s.blur_px);
  cv::Mat edges;
  cv::Canny(grey, edges, s.canny_low, s.canny_high);
  cv::Mat not_edge = edges == 0, dist;
  cv::distanceTransform(not_edge, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  dist.convertTo(dist, CV_32F);
  cv::exp(dist.mul(dist) * (-0.5 / (s.sigma_px * s.sigma_px)), f.field);

  const std::vector<int> ring = assign_rings(
      frame.cloud, s.ring_elevations_deg.empty() ? hdl64e_elevations_deg() : s.ring_elevations_deg);
  DepthEdgeSettings de;
  de.jump_m = s.jump_m;
  de.jump_rel = s.jump_rel;
  de.max_azimuth_gap_rad = 3.0 * 2.0 * M_PI / s.firings_per_revolution;
  de.min_smooth_run = s.min_smooth_run;
  for (std::size_t i : depth_edge_points(frame.cloud, ring, de)) {
    const LidarPoint& p = frame.cloud.points[i];
    f.edges.emplace_back(p.x, p.y, p.z);
  }
  for (std::size_t i = 0; i < frame.cloud.size(); i += static_cast<std::size_t>(s.sample_stride)) {
    const LidarPoint& p = frame.cloud.points[i];
    f.sample.emplace_back(p.x, p.y, p.z);
  }
  return f;
}

EdgeScore edge_score(const std::vector<EdgeFrame>& frames, const SE3& T, int min_edge_points) {
  EdgeScore score;
  if (frames.empty()) return score;
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  double sum = 0.0;
  for (const EdgeFrame& f : frames) {
    std::size_t ne = 0, ns = 0;
    const double e = field_mean(f, f.edges, R, t, ne);
    const double a = field_mean(f, f.sample, R, t, ns);
    if (ne < static_cast<std::size_t>(min_edge_points) || ns == 0) return score;
    score.edges_in_view += ne;
    sum += e - a;
  }
  score.valid = true;
  score.contrast = sum / static_cast<double>(frames.size());
  return score;
}

EdgeRefineResult edge_refine(const std::vector<EdgeFrame>& frames, const SE3& T_start,
                             const EdgeRefineSettings& s, std::uint64_t seed,
                             const std::atomic<bool>* cancel, int threads) {
  EdgeRefineResult r;
  r.T = T_start;
  r.start = r.best = edge_score(frames, T_start, s.min_edge_points);
  r.evaluations = 1;
  if (!r.start.valid) return r;
  double rot = s.rotation_range_deg * kDeg, trans = s.translation_range_m;
  for (int round = 0; round < s.rounds; ++round) {
    if (cancel != nullptr && cancel->load()) {
      r.cancelled = true;
      break;
    }
    Rng rng(mix_seed(seed, 11, static_cast<std::uint64_t>(round)));
    std::vector<SE3> poses(static_cast<std::size_t>(s.samples));
    for (SE3& pose : poses) {
      Vec6 v;
      for (int a = 0; a < 3; ++a) v[a] = rng.uniform(-rot, rot);
      for (int a = 3; a < 6; ++a) v[a] = rng.uniform(-trans, trans);
      if (s.hold_optical_axis) v[5] = 0.0;
      pose = delta_transform(v) * r.T;
    }
    std::vector<EdgeScore> scores(poses.size());
    parallel_for(poses.size(), threads, [&](std::size_t j, int) {
      scores[j] = edge_score(frames, poses[j], s.min_edge_points);
    });
    r.evaluations += poses.size();
    std::size_t best = poses.size();
    for (std::size_t j = 0; j < poses.size(); ++j)
      if (scores[j].valid && (best == poses.size() || scores[j].contrast > scores[best].contrast))
        best = j;
    if (best < poses.size() && scores[best].contrast > r.best.contrast + s.min_improvement) {
      r.T = poses[best];
      r.best = scores[best];
      ++r.moves;
    }
    rot /= 2.0;
    trans /= 2.0;
  }
  return r;
}

}  // namespace calibench::calib_anything
