// ca_diagnose: looks at the Calib-Anything objective on a dataset's frames, where the ground
// truth is known, to find why a search ends where it ends (not part of the default build:
// `ninja ca_diagnose`).
//
//   ca_diagnose DATASET [--config ca.yaml] [--range DEG,M] [--frames 0,1,2] [--random N]
//               [--landscape] [--trials N] [--joint] [--segeval] [--set YAML]
//
// --landscape: per frame, the score and its parts at T_gt, the masks, and a rotation grid
//   (+-6 deg in 1 deg steps) and translation lines (+-0.3 m) around T_gt: how many poses beat
//   T_gt, the best of them and which term makes it win.
// --random N: N random poses uniform per axis within the range around T_gt: how many beat it,
//   and the Spearman correlation of the score with the pose errors.
// --segeval: the built-in segmenter against the instance masks (boundary recall,
//   under-segmentation error).
// --trials N: the method end to end from N uniform decalibrations (sampler seed 2026) per
//   frame; --joint scores all listed frames jointly (the first is calibrated).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "calibench/calib_anything/calib_anything.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/random.hpp"

namespace ca = calibench::calib_anything;
using calibench::Frame;
using calibench::SE3;

namespace {

constexpr double kDeg = M_PI / 180.0;

double rot_err_deg(const SE3& a, const SE3& b) {
  return calibench::rotation_distance(a.linear(), b.linear()) / kDeg;
}
// calibench's metrics v2: |t(E)| with E = T_est * T_gt^-1.
double trans_err_cm(const SE3& a, const SE3& b) {
  return (a * b.inverse()).translation().norm() * 100.0;
}

void print_score(const char* what, const ca::Score& s) {
  std::printf(
      "  %-10s valid %d obj %.5f  N %.4f I %.4f S %.4f C %.4f masks %d pts_in %zu pts_scored "
      "%zu\n",
      what, s.valid ? 1 : 0, s.objective, s.normal, s.intensity, s.segment, s.cluster,
      s.masks_scored,
      s.points_in_image, s.points_scored);
}

void landscape(const std::vector<const Frame*>& fs, const ca::CalibAnythingSettings& s,
               const ca::MaskProvider& masks, double rot, double trans) {
  const SE3& T = fs.front()->T_cam_lidar;
  ca::Problem p = ca::prepare_problem(fs, T, rot, trans, s, masks);
  if (!p.failure.empty()) {
    std::printf("  failure: %s\n", p.failure.c_str());
    return;
  }
  const ca::MaskSet& m = p.frames[0].masks;
  const double area = static_cast<double>(m.labels.total());
  std::vector<int> sizes = m.pixel_count;
  std::sort(sizes.rbegin(), sizes.rend());
  std::printf("  %zu points, %zu masks (min %d px to score), %zu segments; largest masks %%:",
              p.points, p.masks, p.frames[0].min_mask_pixels, p.segments);
  for (std::size_t k = 0; k < std::min<std::size_t>(8, sizes.size()); ++k)
    std::printf(" %.1f", 100.0 * sizes[k] / area);
  std::printf("\n");
  const ca::Scorer scorer(std::move(p.frames), s.score, s.search.threads);
  const ca::Score at_gt = scorer.evaluate(T);
  print_score("T_gt", at_gt);
  const std::vector<ca::Vec6> grid = ca::rotation_grid(6, 1.0 * kDeg);
  std::vector<SE3> poses;
  for (const auto& v : grid) poses.push_back(ca::delta_transform(v) * T);
  const std::vector<ca::Score> scores = scorer.evaluate_batch(poses);
  std::size_t best = 0, above = 0, valid = 0;
  for (std::size_t k = 0; k < scores.size(); ++k) {
    if (!scores[k].valid) continue;
    ++valid;
    if (scores[k].objective > at_gt.objective) ++above;
    if (!scores[best].valid || scores[k].objective > scores[best].objective) best = k;
  }
  std::printf(
      "  rotation grid +-6 deg / 1 deg: %zu valid, %zu above T_gt; best at %.1f deg "
      "(r %+.0f p %+.0f y %+.0f)\n",
      valid, above, rot_err_deg(poses[best], T), grid[best][0] / kDeg, grid[best][1] / kDeg,
      grid[best][2] / kDeg);
  print_score("best rot", scores[best]);
  // Translation grid +-0.3 m in 0.1 m steps at the true rotation.
  std::vector<SE3> tposes;
  std::vector<ca::Vec6> tvars;
  for (int i = -3; i <= 3; ++i)
    for (int j = -3; j <= 3; ++j)
      for (int k = -3; k <= 3; ++k) {
        ca::Vec6 v = ca::Vec6::Zero();
        v << 0, 0, 0, 0.1 * i, 0.1 * j, 0.1 * k;
        tvars.push_back(v);
        tposes.push_back(ca::delta_transform(v) * T);
      }
  const std::vector<ca::Score> tscores = scorer.evaluate_batch(tposes);
  std::size_t tbest = 0, tabove = 0;
  for (std::size_t k = 0; k < tscores.size(); ++k) {
    if (!tscores[k].valid) continue;
    if (tscores[k].objective > at_gt.objective) ++tabove;
    if (!tscores[tbest].valid || tscores[k].objective > tscores[tbest].objective) tbest = k;
  }
  std::printf("  translation grid +-0.3 m / 0.1 m: %zu above T_gt; best at (%+.1f %+.1f %+.1f) m\n",
              tabove, tvars[tbest][3], tvars[tbest][4], tvars[tbest][5]);
  print_score("best tr", tscores[tbest]);
  // 1D profiles per axis.
  for (int axis = 0; axis < 6; ++axis) {
    std::printf("  axis %d:", axis);
    for (int k = -3; k <= 3; ++k) {
      ca::Vec6 v = ca::Vec6::Zero();
      v[axis] = axis < 3 ? 2.0 * k * kDeg : 0.1 * k;
      const ca::Score sc = scorer.evaluate(ca::delta_transform(v) * T);
      std::printf(" %+.4f", sc.valid ? sc.objective - at_gt.objective : -9.0);
    }
    std::printf("\n");
  }
}

// Random poses uniform per axis within +-rot / +-trans around T_gt (seeded): how many score
// above T_gt, and how the score ranks them by their distance to it (Spearman correlation of
// the objective with the rotation and translation errors; negative is right).
void random_landscape(const std::vector<const Frame*>& fs, const ca::CalibAnythingSettings& s,
                      const ca::MaskProvider& masks, double rot, double trans, int n) {
  const SE3& T = fs.front()->T_cam_lidar;
  ca::Problem p = ca::prepare_problem(fs, T, rot, trans, s, masks);
  if (!p.failure.empty()) {
    std::printf("  failure: %s\n", p.failure.c_str());
    return;
  }
  const ca::Scorer scorer(std::move(p.frames), s.score, s.search.threads);
  const ca::Score at_gt = scorer.evaluate(T);
  calibench::Rng rng(calibench::mix_seed(77, 1, 0));
  std::vector<SE3> poses;
  std::vector<double> er, et;
  for (int k = 0; k < n; ++k) {
    ca::Vec6 v;
    for (int a = 0; a < 3; ++a) v[a] = rng.uniform(-rot, rot);
    for (int a = 3; a < 6; ++a) v[a] = rng.uniform(-trans, trans);
    poses.push_back(ca::delta_transform(v) * T);
    er.push_back(rot_err_deg(poses.back(), T));
    et.push_back(trans_err_cm(poses.back(), T));
  }
  const std::vector<ca::Score> sc = scorer.evaluate_batch(poses);
  std::vector<double> obj;
  int above = 0, valid = 0;
  std::size_t best = 0;
  for (int k = 0; k < n; ++k) {
    obj.push_back(sc[k].valid ? sc[k].objective : -1e9);
    if (sc[k].valid) ++valid;
    if (sc[k].valid && sc[k].objective > at_gt.objective) ++above;
    if (obj[k] > obj[best]) best = static_cast<std::size_t>(k);
  }
  auto ranks = [](const std::vector<double>& x) {
    std::vector<std::size_t> idx(x.size());
    for (std::size_t k = 0; k < idx.size(); ++k) idx[k] = k;
    std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return x[a] < x[b]; });
    std::vector<double> r(x.size());
    for (std::size_t k = 0; k < idx.size(); ++k) r[idx[k]] = static_cast<double>(k);
    return r;
  };
  auto spearman = [&](const std::vector<double>& a, const std::vector<double>& b) {
    const std::vector<double> ra = ranks(a), rb = ranks(b);
    const double m = (static_cast<double>(a.size()) - 1) / 2.0;
    double sab = 0, saa = 0, sbb = 0;
    for (std::size_t k = 0; k < a.size(); ++k) {
      sab += (ra[k] - m) * (rb[k] - m);
      saa += (ra[k] - m) * (ra[k] - m);
      sbb += (rb[k] - m) * (rb[k] - m);
    }
    return sab / std::sqrt(saa * sbb);
  };
  std::printf(
      "  random %d poses (+-%.0f deg, +-%.2f m per axis): %d valid, %d above T_gt; "
      "spearman(obj, rot err) %+.2f, (obj, trans err) %+.2f; best %.1f deg %.0f cm\n",
      n, rot / kDeg, trans, valid, above, spearman(obj, er), spearman(obj, et), er[best],
      et[best]);
  print_score("T_gt", at_gt);
  print_score("best", sc[best]);
}

// The built-in segmenter's regions against the renderer's instance masks: region count,
// boundary recall (share of instance-boundary pixels within 2 px of a region boundary) and
// under-segmentation error (Neubert & Protzel: sum over instances g and regions r meeting it
// of min(|r & g|, |r - g|), over the pixel count).
void segment_eval(const Frame& f, const ca::SegmenterSettings& seg) {
  if (f.instance_mask.empty() || f.image.empty()) {
    std::printf("  no instance mask or image\n");
    return;
  }
  cv::Mat gt;
  f.instance_mask.convertTo(gt, CV_32S);
  const cv::Mat regions = ca::segment_image(f.image, seg);
  auto boundary = [](const cv::Mat& ids) {
    cv::Mat b(ids.size(), CV_8U, cv::Scalar(0));
    for (int v = 0; v < ids.rows; ++v)
      for (int u = 0; u < ids.cols; ++u) {
        const int a = ids.at<int>(v, u);
        if ((u + 1 < ids.cols && ids.at<int>(v, u + 1) != a) ||
            (v + 1 < ids.rows && ids.at<int>(v + 1, u) != a))
          b.at<uchar>(v, u) = 255;
      }
    return b;
  };
  const cv::Mat bg = boundary(gt), br = boundary(regions);
  cv::Mat near;
  cv::dilate(br, near, cv::Mat::ones(5, 5, CV_8U));
  long gt_px = 0, hit = 0;
  for (int v = 0; v < bg.rows; ++v)
    for (int u = 0; u < bg.cols; ++u)
      if (bg.at<uchar>(v, u)) {
        ++gt_px;
        if (near.at<uchar>(v, u)) ++hit;
      }
  std::map<std::pair<int, int>, long> overlap;
  std::map<int, long> region_area;
  for (int v = 0; v < gt.rows; ++v)
    for (int u = 0; u < gt.cols; ++u) {
      ++overlap[{gt.at<int>(v, u), regions.at<int>(v, u)}];
      ++region_area[regions.at<int>(v, u)];
    }
  double use = 0;
  for (const auto& [gr, n] : overlap)
    use += static_cast<double>(std::min(n, region_area[gr.second] - n));
  use /= static_cast<double>(gt.total());
  std::printf("  segments %zu, boundary recall %.3f, under-segmentation error %.3f\n",
              region_area.size(), gt_px > 0 ? static_cast<double>(hit) / gt_px : 0.0, use);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: ca_diagnose DATASET [--config Y] [--range D,M] [--frames a,b] "
                 "[--landscape] [--trials N] [--joint]\n");
    return 2;
  }
  const std::string data = argv[1];
  YAML::Node config(YAML::NodeType::Map);
  double range_deg = 5, range_m = 0.2;
  std::vector<int> frame_list;
  bool do_landscape = false, joint = false, do_segeval = false;
  int trials = 0, random_n = 0;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc)
      config = YAML::LoadFile(argv[++i]);
    else if (a == "--set" && i + 1 < argc) {
      const YAML::Node extra = YAML::Load(argv[++i]);
      for (const auto& e : extra) {
        if (e.second.IsMap() && config[e.first.as<std::string>()]) {
          for (const auto& g : e.second) config[e.first.as<std::string>()][g.first] = g.second;
        } else {
          config[e.first] = e.second;
        }
      }
    } else if (a == "--range" && i + 1 < argc)
      std::sscanf(argv[++i], "%lf,%lf", &range_deg, &range_m);
    else if (a == "--frames" && i + 1 < argc) {
      std::string list = argv[++i];
      std::size_t pos = 0;
      while (pos < list.size()) {
        frame_list.push_back(std::atoi(list.c_str() + pos));
        pos = list.find(',', pos);
        if (pos == std::string::npos) break;
        ++pos;
      }
    } else if (a == "--landscape")
      do_landscape = true;
    else if (a == "--trials" && i + 1 < argc)
      trials = std::atoi(argv[++i]);
    else if (a == "--joint")
      joint = true;
    else if (a == "--segeval")
      do_segeval = true;
    else if (a == "--random" && i + 1 < argc)
      random_n = std::atoi(argv[++i]);
    else {
      std::fprintf(stderr, "unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  const ca::CalibAnythingSettings s = ca::settings_from_yaml(config);
  const auto provider = ca::make_mask_provider(s);
  const auto dataset = calibench::open_dataset(data);
  if (frame_list.empty())
    for (std::size_t k = 0; k < dataset->size(); ++k) frame_list.push_back(static_cast<int>(k));
  std::vector<Frame> frames;
  for (int k : frame_list) frames.push_back(dataset->load(static_cast<std::size_t>(k)));
  const double rot = range_deg * kDeg, trans = range_m;
  if (do_landscape) {
    if (joint) {
      std::vector<const Frame*> all;
      for (const Frame& f : frames) all.push_back(&f);
      std::printf("joint over %zu frames\n", all.size());
      landscape(all, s, *provider, rot, trans);
    } else {
      for (const Frame& f : frames) {
        std::printf("frame %s\n", f.id.c_str());
        landscape({&f}, s, *provider, rot, trans);
      }
    }
  }
  if (do_segeval) {
    for (const Frame& f : frames) {
      std::printf("frame %s\n", f.id.c_str());
      segment_eval(f, s.segmenter);
    }
  }
  if (random_n > 0) {
    for (const Frame& f : frames) {
      std::printf("frame %s\n", f.id.c_str());
      random_landscape({&f}, s, *provider, rot, trans, random_n);
    }
  }
  if (trials > 0) {
    const calibench::DecalibrationSampler sampler(
        calibench::DecalibRange::from_deg_m(range_deg, range_m),
        calibench::DecalibProtocol::kUniformPerAxis, 2026);
    ca::CalibAnythingMethod method(s);
    int better = 0, total = 0;
    for (std::size_t fi = 0; fi < (joint ? 1 : frames.size()); ++fi) {
      const Frame& f = frames[fi];
      for (int t = 0; t < trials; ++t) {
        const SE3 T_init = sampler.perturb(f.T_cam_lidar, static_cast<std::uint64_t>(t));
        calibench::methods::Context context;
        context.seed = static_cast<std::uint64_t>(t);
        context.max_rotation_rad = rot;
        context.max_translation_m = trans;
        if (joint)
          for (std::size_t k = 1; k < frames.size(); ++k)
            context.extra_frames.push_back(&frames[k]);
        const auto est = calibench::methods::run_method(method, f, T_init, context);
        const double r0 = rot_err_deg(T_init, f.T_cam_lidar),
                     t0 = trans_err_cm(T_init, f.T_cam_lidar);
        const double r1 = rot_err_deg(est.T_est, f.T_cam_lidar),
                     t1 = trans_err_cm(est.T_est, f.T_cam_lidar);
        const bool closer = est.ok && r1 < r0 && t1 < t0;
        // Objective or search? The score (prepared from T_init, as the method does) at the
        // result and at the truth.
        {
          std::vector<const Frame*> fs{&f};
          for (const Frame* e : context.extra_frames) fs.push_back(e);
          ca::Problem p = ca::prepare_problem(fs, T_init, rot, trans, s, *provider);
          if (p.failure.empty()) {
            const ca::Scorer scorer(std::move(p.frames), s.score, s.search.threads);
            const ca::Score at_est = scorer.evaluate(est.T_est),
                            at_gt = scorer.evaluate(f.T_cam_lidar);
            std::printf(
                "  objective at result %.5f (valid %d), at truth %.5f (valid %d): %s\n",
                at_est.objective, at_est.valid ? 1 : 0, at_gt.objective, at_gt.valid ? 1 : 0,
                at_gt.valid && at_gt.objective > at_est.objective ? "search failed"
                                                                  : "objective prefers the result");
          }
        }
        better += closer ? 1 : 0;
        ++total;
        std::printf(
            "frame %s trial %d: start %.2f deg %.1f cm -> %.2f deg %.1f cm %s  (%.1f s) %s\n",
            f.id.c_str(), t, r0, t0, r1, t1, closer ? "CLOSER" : "worse", est.seconds,
            est.ok ? "" : est.failure_reason.c_str());
        std::fflush(stdout);
      }
    }
    std::printf("closer in %d of %d\n", better, total);
  }
  return 0;
}
