#include "calibench/calib_anything/score.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <unordered_map>

#include "calibench/core/parallel.hpp"

namespace calibench::calib_anything {
namespace {

// The camera model's projection written out for one pose (offset folded into t, distortion
// looked up once), rounded to the nearest pixel as the public code's cvRound. Both evaluators
// use it, so they see the same pixels.
class PixelProjector {
 public:
  PixelProjector(const CameraModel& camera, const Mat3& R, const Vec3& t)
      : camera_(camera), R_(R), t_(t + camera.offset), distorted_(camera.has_distortion()) {}
  bool operator()(const LabelledPoint& p, int& u, int& v) const {
    const Vec3 q = R_ * Vec3(p.x, p.y, p.z) + t_;
    if (!(q.z() > 1e-6)) return false;
    double x = q.x() / q.z(), y = q.y() / q.z();
    if (distorted_) {
      double xd, yd;
      camera_.distort(x, y, xd, yd);
      x = xd;
      y = yd;
    }
    const double px = camera_.fx * x + camera_.cx, py = camera_.fy * y + camera_.cy;
    // The range test first keeps the integer conversion safe.
    if (!(px > -0.5 && px < camera_.width - 0.5 && py > -0.5 && py < camera_.height - 0.5))
      return false;
    u = static_cast<int>(std::lround(px));
    v = static_cast<int>(std::lround(py));
    return u >= 0 && v >= 0 && u < camera_.width && v < camera_.height;
  }

 private:
  const CameraModel& camera_;
  Mat3 R_;
  Vec3 t_;
  bool distorted_;
};

// What one frame contributes: either rejected, or the weighted means over its masks.
struct FrameScore {
  bool valid = false;
  double normal = 0, intensity = 0, segment = 0, cluster = 0;
  double coverage = 1.0;  ///< the factor of ScoreSettings::coverage_exponent (1: off)
  int masks_scored = 0;
  std::size_t points_in_image = 0;
  std::size_t points_scored = 0;
};

// Per-mask sums, the same in both evaluators.
struct MaskScore {
  double normal = 0, intensity = 0, segment = 0;
  double weight = 0, segment_weight = 0;
  bool has_segment = false;
};

double segment_consistency(std::vector<int>& counts, double& total) {
  std::sort(counts.begin(), counts.end(), std::greater<int>());
  double k = 1.0, sum = 0.0;
  total = 0.0;
  for (int c : counts) {
    sum += c * k;
    k *= 0.5;
    total += c;
  }
  return total > 0 ? sum / total : 0.0;
}

double xlogx(double x) { return x > 0 ? x * std::log(x) : 0.0; }

// segment_term: nmi. The normalised mutual information of (mask, 3D segment) over the points
// in scored masks, I(M; S) / sqrt(H(M) H(S)) with I = H(M) + H(S) - H(M, S), from the joint
// counts, added one scored mask at a time (add per segment, then end_mask). With N points and
// sum x log x over the joint counts (A), the mask totals (B) and the segment totals (C):
// H(M, S) = log N - A / N, H(M) = log N - B / N, H(S) = log N - C / N.
class MaskSegmentInformation {
 public:
  void add(int segment, double count) {
    if (static_cast<std::size_t>(segment) >= segment_total_.size())
      segment_total_.resize(static_cast<std::size_t>(segment) + 1, 0.0);
    if (segment_total_[segment] == 0.0) touched_.push_back(segment);
    segment_total_[segment] += count;
    joint_ += xlogx(count);
    mask_ += count;
  }
  void end_mask() {
    masks_ += xlogx(mask_);
    n_ += mask_;
    mask_ = 0.0;
  }
  /// The NMI of what was added (0 when either entropy is 0); clears the accumulators.
  double take() {
    double segments = 0.0;
    for (int sg : touched_) {
      segments += xlogx(segment_total_[sg]);
      segment_total_[sg] = 0.0;
    }
    touched_.clear();
    double nmi = 0.0;
    if (n_ > 0) {
      const double log_n = std::log(n_);
      const double h_joint = log_n - joint_ / n_, h_mask = log_n - masks_ / n_,
                   h_segment = log_n - segments / n_;
      if (h_mask > 1e-12 && h_segment > 1e-12)
        nmi = std::clamp((h_mask + h_segment - h_joint) / std::sqrt(h_mask * h_segment), 0.0, 1.0);
    }
    joint_ = masks_ = n_ = mask_ = 0.0;
    return nmi;
  }

 private:
  std::vector<double> segment_total_;
  std::vector<int> touched_;
  double joint_ = 0, masks_ = 0, n_ = 0, mask_ = 0;
};

// The weight of a mask (or cluster) of n points in a mean: its point count for the paper's and
// the code's forms; for the balanced form as `mask_weight` says.
double mask_weight(double n, const ScoreSettings& s) {
  if (s.form != ScoreForm::kBalanced || s.mask_weight == MaskWeight::kPoints) return n;
  if (s.mask_weight == MaskWeight::kSqrt) return std::sqrt(n);
  return n > 0 ? 1.0 : 0.0;
}

// Cluster-to-mask consistency of one frame (form: balanced): for each cluster (segment id >=
// n_planes), the segment-consistency formula over its point counts per scored mask, averaged
// over clusters with at least min_points_per_mask points, weighted by mask_weight. `pairs` is
// (segment, count) per scored mask and segment; it is sorted here. Returns -1 when no cluster
// qualifies.
double cluster_consistency(std::vector<std::pair<int, int>>& pairs, std::vector<int>& counts,
                           const ScoreSettings& s, int stride) {
  std::sort(pairs.begin(), pairs.end());
  double sum = 0, wsum = 0;
  const double min_points = static_cast<double>(s.min_points_per_mask) / stride;
  for (std::size_t a = 0; a < pairs.size();) {
    std::size_t b = a;
    counts.clear();
    while (b < pairs.size() && pairs[b].first == pairs[a].first) counts.push_back(pairs[b++].second);
    double total = 0;
    const double c = segment_consistency(counts, total);
    if (total >= min_points) {
      const double w = mask_weight(total, s);
      sum += w * c;
      wsum += w;
    }
    a = b;
  }
  return wsum > 0 ? sum / wsum : -1.0;
}

// Weighted means of the masks that passed the filters (public code: Util::WeightMean).
FrameScore reduce(const std::vector<MaskScore>& masks, std::size_t points_in_image,
                  const ScoreFrame& frame, const ScoreSettings& s, int stride, double cluster,
                  double nmi) {
  FrameScore f;
  f.points_in_image = points_in_image;
  f.cluster = cluster < 0 ? 0.0 : cluster;
  double w = 0, ws = 0;
  for (const MaskScore& m : masks) {
    f.points_scored += static_cast<std::size_t>(m.weight);
    const double mw = mask_weight(m.weight, s);
    f.normal += mw * m.normal;
    f.intensity += mw * m.intensity;
    w += mw;
    if (m.has_segment) {
      const double sw = mask_weight(m.segment_weight, s);
      f.segment += sw * m.segment;
      ws += sw;
    }
  }
  f.masks_scored = static_cast<int>(masks.size());
  if (masks.empty() || w <= 0 || ws <= 0) return f;  // the public code adds its worst loss
  f.normal /= w;
  f.intensity /= w;
  f.segment = s.segment_term == SegmentTerm::kNmi ? nmi : f.segment / ws;
  // Too few points left in scored masks, against T_init (scored_init is 0 while it is taken).
  const double scored_init = static_cast<double>(frame.scored_init) / stride;
  f.valid = !(static_cast<double>(f.points_scored) < s.min_scored_ratio * scored_init);
  if (s.coverage_exponent > 0 && scored_init > 0) {
    const double share = static_cast<double>(f.points_scored) / (s.coverage_tolerance * scored_init);
    f.coverage = std::pow(std::min(1.0, share), s.coverage_exponent);
  }
  return f;
}

Score combine(const std::vector<FrameScore>& frames, const ScoreSettings& s) {
  const bool balanced = s.form == ScoreForm::kBalanced;
  const bool paper = s.form == ScoreForm::kPaper || balanced;  // maximised
  const ScoreWeights& w = balanced                    ? s.balanced_weights
                          : s.form == ScoreForm::kPaper ? s.paper_weights
                                                        : s.code_weights;
  Score out;
  out.coverage = 0.0;  // summed over valid frames below
  double value = 0;
  for (const FrameScore& f : frames) {
    if (!f.valid) {
      value += paper ? 0.0 : 2.0;  // a rejected frame scores worst
      continue;
    }
    const double weighted = f.coverage * (w.normal * f.normal + w.intensity * f.intensity +
                                          w.segment * f.segment +
                                          (balanced ? w.cluster * f.cluster : 0.0));
    value += paper ? weighted + w.mask_count * f.masks_scored
                   : 2.0 - weighted - w.mask_count * f.masks_scored;
    out.normal += f.normal;
    out.intensity += f.intensity;
    out.segment += f.segment;
    out.cluster += f.cluster;
    out.coverage += f.coverage;
    out.masks_scored += f.masks_scored;
    ++out.frames_valid;
  }
  for (const FrameScore& f : frames) {
    out.points_in_image += f.points_in_image;
    out.points_scored += f.points_scored;
  }
  if (out.frames_valid == 0) {
    out.coverage = 1.0;
    return out;
  }
  out.normal /= out.frames_valid;
  out.intensity /= out.frames_valid;
  out.segment /= out.frames_valid;
  out.cluster /= out.frames_valid;
  out.coverage /= out.frames_valid;
  out.value = value / static_cast<double>(frames.size());
  out.objective = paper ? out.value : -out.value;
  out.valid = true;
  return out;
}

// The public code's two rejection tests, on counts both evaluators gather the same way.
bool rejected(const ScoreFrame& f, const ScoreSettings& s, std::size_t in_image,
              std::size_t in_bottom_band, int stride) {
  const double h = f.camera.height, w = f.camera.width;
  const double needed_bottom = s.bottom_band_min_ratio * f.points_per_pixel * 0.1 * h * w / stride;
  if (static_cast<double>(in_bottom_band) < needed_bottom) return true;
  if (static_cast<double>(in_image) <
      s.min_projected_ratio * static_cast<double>(f.projected_init) / stride)
    return true;
  return in_image == 0;
}

bool in_bottom_band(const ScoreFrame& f, const ScoreSettings& s, int v) {
  const double h = f.camera.height;
  return v > (s.point_range_bottom - 0.1) * h && v < s.point_range_bottom * h;
}

// A mask is scored when it is large enough and holds enough of its expected points.
bool mask_scorable(const ScoreFrame& f, const ScoreSettings& s, int mask, std::size_t n,
                   int stride) {
  if (f.masks.pixel_count[mask] < f.min_mask_pixels) return false;
  const double expected = f.masks.pixel_count[mask] * f.points_per_pixel / stride;
  return !(static_cast<double>(n) < s.min_mask_fill * expected ||
           static_cast<double>(n) < s.min_points_per_mask);
}

// Thread-local accumulators of the fast evaluator.
struct Workspace {
  std::vector<int> pixel;                 // per point: pixel index or -1
  std::vector<double> sums;               // per mask: n, nn[6], sum I, sum I^2 (9 values)
  std::vector<int> hist;                  // per mask x segment: counts
  std::vector<std::vector<int>> touched;  // per mask: segments with a non-zero count
  std::vector<int> counts;
  std::vector<MaskScore> scored;
  std::vector<std::pair<int, int>> cluster_pairs;  // (cluster segment, count) per scored mask
  MaskSegmentInformation information;              // segment_term: nmi
};

constexpr int kSums = 9;

FrameScore evaluate_frame_fast(const ScoreFrame& f, const ScoreSettings& s, const Mat3& R,
                               const Vec3& t, int stride, Workspace& ws) {
  const std::size_t n_points = f.points.size();
  const int n_masks = static_cast<int>(f.masks.size());
  const int n_seg = std::max(1, f.n_segments);
  ws.pixel.assign(n_points, -1);
  std::size_t in_image = 0, in_band = 0;
  const int width = f.camera.width;
  const PixelProjector project(f.camera, R, t);
  for (std::size_t i = 0; i < n_points; i += stride) {
    int u, v;
    if (!project(f.points[i], u, v)) continue;
    ws.pixel[i] = v * width + u;
    ++in_image;
    if (in_bottom_band(f, s, v)) ++in_band;
  }
  FrameScore out;
  out.points_in_image = in_image;
  if (rejected(f, s, in_image, in_band, stride)) return out;  // early rejection

  ws.sums.assign(static_cast<std::size_t>(n_masks) * kSums, 0.0);
  if (ws.hist.size() != static_cast<std::size_t>(n_masks) * n_seg)
    ws.hist.assign(static_cast<std::size_t>(n_masks) * n_seg, 0);
  ws.touched.resize(n_masks);
  const uchar* labels = f.masks.labels.ptr<uchar>(0);
  for (std::size_t i = 0; i < n_points; i += stride) {
    const int pix = ws.pixel[i];
    if (pix < 0) continue;
    const uchar* ids = labels + 4 * static_cast<std::size_t>(pix);
    const ScoreFrame::PointStats& st = f.stats[i];
    const int seg = f.points[i].segment;
    for (int c = 0; c < 4 && ids[c] != 0; ++c) {
      const int m = ids[c] - 1;
      double* a = &ws.sums[static_cast<std::size_t>(m) * kSums];
      a[0] += 1.0;
      for (int k = 0; k < 6; ++k) a[1 + k] += st.nn[k];
      a[7] += st.intensity;
      a[8] += st.intensity2;
      if (seg >= 0) {
        int& h = ws.hist[static_cast<std::size_t>(m) * n_seg + seg];
        if (h++ == 0) ws.touched[m].push_back(seg);
      }
    }
  }
  ws.scored.clear();
  ws.cluster_pairs.clear();
  const bool clusters = s.form == ScoreForm::kBalanced && s.balanced_weights.cluster != 0.0;
  const bool nmi = s.segment_term == SegmentTerm::kNmi;
  for (int m = 0; m < n_masks; ++m) {
    const double* a = &ws.sums[static_cast<std::size_t>(m) * kSums];
    const std::size_t n = static_cast<std::size_t>(a[0]);
    std::vector<int>& touched = ws.touched[m];
    if (n > 0 && mask_scorable(f, s, m, n, stride)) {
      MaskScore ms;
      const double nd = static_cast<double>(n);
      // sum_ij (n_i . n_j)^2 = ||sum_i n_i n_i^T||_F^2: O(N) instead of the N x N Gram matrix.
      const double frob =
          a[1] * a[1] + a[2] * a[2] + a[3] * a[3] + 2.0 * (a[4] * a[4] + a[5] * a[5] + a[6] * a[6]);
      ms.normal = frob / (nd * nd);
      const double mean = a[7] / nd;
      const double var = std::max(0.0, a[8] / nd - mean * mean);
      ms.intensity = 1.0 - std::sqrt(var);
      ms.weight = nd;
      if (!touched.empty()) {
        ws.counts.clear();
        for (int sg : touched)
          ws.counts.push_back(ws.hist[static_cast<std::size_t>(m) * n_seg + sg]);
        ms.segment = segment_consistency(ws.counts, ms.segment_weight);
        ms.has_segment = true;
        if (nmi) {
          for (int sg : touched)
            ws.information.add(sg, ws.hist[static_cast<std::size_t>(m) * n_seg + sg]);
          ws.information.end_mask();
        }
        if (clusters) {
          for (int sg : touched)
            if (sg >= f.n_planes)
              ws.cluster_pairs.push_back({sg, ws.hist[static_cast<std::size_t>(m) * n_seg + sg]});
        }
      }
      ws.scored.push_back(ms);
    }
    for (int sg : touched) ws.hist[static_cast<std::size_t>(m) * n_seg + sg] = 0;
    touched.clear();
  }
  const double cluster =
      clusters ? cluster_consistency(ws.cluster_pairs, ws.counts, s, stride) : -1.0;
  return reduce(ws.scored, in_image, f, s, stride, cluster, nmi ? ws.information.take() : -1.0);
}

FrameScore evaluate_frame_direct(const ScoreFrame& f, const ScoreSettings& s, const Mat3& R,
                                 const Vec3& t) {
  const int n_masks = static_cast<int>(f.masks.size());
  std::vector<std::vector<float>> normals(n_masks), intensity(n_masks);
  std::vector<std::unordered_map<int, int>> segments(n_masks);
  std::size_t in_image = 0, in_band = 0;
  const PixelProjector project(f.camera, R, t);
  for (const LabelledPoint& p : f.points) {
    int u, v;
    if (!project(p, u, v)) continue;
    ++in_image;
    if (in_bottom_band(f, s, v)) ++in_band;
    const cv::Vec4b ids = f.masks.labels.at<cv::Vec4b>(v, u);
    for (int c = 0; c < 4 && ids[c] != 0; ++c) {
      const int m = ids[c] - 1;
      normals[m].insert(normals[m].end(), {p.nx, p.ny, p.nz});
      intensity[m].push_back(p.intensity);
      if (p.segment >= 0) ++segments[m][p.segment];
    }
  }
  FrameScore out;
  out.points_in_image = in_image;
  if (rejected(f, s, in_image, in_band, 1)) return out;
  std::vector<MaskScore> scored;
  std::vector<std::pair<int, int>> cluster_pairs;
  const bool clusters = s.form == ScoreForm::kBalanced && s.balanced_weights.cluster != 0.0;
  const bool nmi = s.segment_term == SegmentTerm::kNmi;
  MaskSegmentInformation information;
  for (int m = 0; m < n_masks; ++m) {
    const std::size_t n = intensity[m].size();
    if (n == 0 || !mask_scorable(f, s, m, n, 1)) continue;
    MaskScore ms;
    // The public code's normal consistency: the mean of the N x N Gram matrix of the mask's
    // normals (|.| or squared), summed pair by pair in O(N^2) time (O(N) memory).
    const float* nv = normals[m].data();
    double pair_sum = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double xi = nv[3 * i], yi = nv[3 * i + 1], zi = nv[3 * i + 2];
      double row = 0.0;
      for (std::size_t j = 0; j < n; ++j) {
        const double d = xi * nv[3 * j] + yi * nv[3 * j + 1] + zi * nv[3 * j + 2];
        row += s.normal_term == NormalTerm::kSquared ? d * d : std::abs(d);
      }
      pair_sum += row;
    }
    ms.normal = pair_sum / (static_cast<double>(n) * static_cast<double>(n));
    double mean = 0;
    for (float x : intensity[m]) mean += x;
    mean /= static_cast<double>(n);
    double var = 0;
    for (float x : intensity[m]) var += (x - mean) * (x - mean);
    ms.intensity = 1.0 - std::sqrt(var / static_cast<double>(n));
    ms.weight = static_cast<double>(n);
    if (!segments[m].empty()) {
      std::vector<int> counts;
      for (const auto& [sg, c] : segments[m]) counts.push_back(c);
      ms.segment = segment_consistency(counts, ms.segment_weight);
      ms.has_segment = true;
      if (nmi) {
        for (const auto& [sg, c] : segments[m]) information.add(sg, c);
        information.end_mask();
      }
      if (clusters) {
        for (const auto& [sg, c] : segments[m])
          if (sg >= f.n_planes) cluster_pairs.push_back({sg, c});
      }
    }
    scored.push_back(ms);
  }
  std::vector<int> counts;
  const double cluster = clusters ? cluster_consistency(cluster_pairs, counts, s, 1) : -1.0;
  return reduce(scored, in_image, f, s, 1, cluster, nmi ? information.take() : -1.0);
}

}  // namespace

bool project_to_pixel(const CameraModel& camera, const Mat3& R, const Vec3& t,
                      const LabelledPoint& p, int& u, int& v) {
  return PixelProjector(camera, R, t)(p, u, v);
}

ScoreFrame make_score_frame(const CameraModel& camera, MaskSet masks, const PreparedCloud& cloud,
                            const SE3& T_init, const ScoreSettings& s) {
  ScoreFrame f;
  f.camera = camera;
  f.masks = std::move(masks);
  f.points = cloud.points;
  f.n_segments = cloud.n_segments();
  f.n_planes = cloud.n_planes;
  const double area = static_cast<double>(camera.width) * camera.height;
  f.min_mask_pixels =
      static_cast<int>(std::min<double>(area / s.min_mask_pixels_divisor, s.min_mask_pixels_cap));
  const Mat3 R = T_init.linear();
  const Vec3 t = T_init.translation();
  const double top = s.point_range_top * camera.height;
  const double bottom = s.point_range_bottom * camera.height;
  std::size_t in_rows = 0;
  for (const LabelledPoint& p : f.points) {
    int u, v;
    if (!project_to_pixel(camera, R, t, p, u, v)) continue;
    ++f.projected_init;
    if (v > top && v < bottom) ++in_rows;
  }
  f.points_per_pixel = static_cast<double>(in_rows) / ((bottom - top) * camera.width);
  f.stats.resize(f.points.size());
  for (std::size_t i = 0; i < f.points.size(); ++i) {
    const LabelledPoint& p = f.points[i];
    f.stats[i] = {{p.nx * p.nx, p.ny * p.ny, p.nz * p.nz, p.nx * p.ny, p.nx * p.nz, p.ny * p.nz},
                  p.intensity,
                  p.intensity * p.intensity};
  }
  if (s.min_scored_ratio > 0 || s.coverage_exponent > 0) {
    Workspace ws;
    f.scored_init = evaluate_frame_fast(f, s, R, t, 1, ws).points_scored;
  }
  return f;
}

Scorer::Scorer(std::vector<ScoreFrame> frames, ScoreSettings settings, int threads)
    : frames_(std::move(frames)), settings_(settings), threads_(threads) {}

Scorer::~Scorer() = default;

Score Scorer::evaluate(const SE3& T, int stride) const {
  if (settings_.normal_term == NormalTerm::kAbsolute) return evaluate_direct(T);
  // One workspace per thread and frame; segment counts always return to zero after use.
  thread_local std::vector<Workspace> ws;
  if (ws.size() < frames_.size()) ws.resize(frames_.size());
  std::vector<FrameScore> per_frame;
  per_frame.reserve(frames_.size());
  for (std::size_t k = 0; k < frames_.size(); ++k) {
    per_frame.push_back(evaluate_frame_fast(frames_[k], settings_, T.linear(), T.translation(),
                                            std::max(1, stride), ws[k]));
  }
  return combine(per_frame, settings_);
}

Score Scorer::evaluate_direct(const SE3& T) const {
  std::vector<FrameScore> per_frame;
  for (const ScoreFrame& f : frames_)
    per_frame.push_back(evaluate_frame_direct(f, settings_, T.linear(), T.translation()));
  return combine(per_frame, settings_);
}

std::vector<Score> Scorer::evaluate_batch(const std::vector<SE3>& poses, bool direct,
                                          int stride) const {
  std::vector<Score> out(poses.size());
  // Poses are independent: each worker scores whole poses (parallel_for, core/parallel.hpp).
  parallel_for(poses.size(), threads_, [&](std::size_t k, int) {
    out[k] = direct ? evaluate_direct(poses[k]) : evaluate(poses[k], stride);
  });
  return out;
}

}  // namespace calibench::calib_anything
