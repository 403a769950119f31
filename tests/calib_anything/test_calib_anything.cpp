// Tests of Calib-Anything on the analytic test scene (ground truth from the scene's extrinsic).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>

#include <opencv2/imgcodecs.hpp>

#include "calibench/calib_anything/calib_anything.hpp"
#include "calibench/calib_anything/edge_refine.hpp"
#include "calibench/calib_anything/preprocess.hpp"
#include "test_scene.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"

namespace ca = calibench::calib_anything;
namespace fs = std::filesystem;
using calibench::Frame;
using calibench::SE3;
using calibench::Vec3;

namespace {

constexpr double kDeg = M_PI / 180.0;

const Frame& scene() {
  static const Frame frame = ca::make_test_frame();
  return frame;
}

ca::CalibAnythingSettings gt_settings() {
  ca::CalibAnythingSettings s;
  s.masks = ca::MaskSource::kGroundTruth;
  return s;
}

// The paper's score and a small version of its schedule: 1 deg coarse grid over +-5 deg, a 7^3
// fine grid, short random rounds.
ca::CalibAnythingSettings small_schedule() {
  ca::CalibAnythingSettings s = ca::paper_settings();
  s.masks = ca::MaskSource::kGroundTruth;
  s.search.coarse_half_steps = 5;
  s.search.fine_half_width = 1.2;
  s.search.fine_step = 0.4;
  s.search.random_samples = 300;
  return s;
}

// A short drive through the test scene: frames 3 m apart (joint scoring, as online
// calibration would use; one frame alone leaves translation weakly observable).
const std::vector<Frame>& sequence() {
  static const std::vector<Frame> frames = [] {
    std::vector<Frame> out;
    for (int k = 1; k <= 2; ++k) {
      ca::TestSceneSettings s;
      s.forward_m = 3.0 * k;
      s.seed = 1 + k;
      out.push_back(ca::make_test_frame(s));
      out.back().id = "00000" + std::to_string(k);
    }
    return out;
  }();
  return frames;
}

struct Prepared {
  ca::Problem problem;
  std::unique_ptr<ca::Scorer> scorer;
};

Prepared prepare(const Frame& frame, const SE3& T_init, double rot, double trans,
                 const ca::CalibAnythingSettings& s) {
  Prepared p;
  ca::GroundTruthMasks masks;
  p.problem = ca::prepare_problem({&frame}, T_init, rot, trans, s, masks);
  EXPECT_EQ(p.problem.failure, "");
  p.scorer = std::make_unique<ca::Scorer>(std::move(p.problem.frames), s.score);
  return p;
}

SE3 rotate_about(const SE3& T, int axis, double angle) {
  ca::Vec6 v = ca::Vec6::Zero();
  v[axis] = angle;
  return ca::delta_transform(v) * T;
}

SE3 shift_along(const SE3& T, int axis, double metres) {
  ca::Vec6 v = ca::Vec6::Zero();
  v[3 + axis] = metres;
  return ca::delta_transform(v) * T;
}

double rot_err_deg(const SE3& a, const SE3& b) {
  return calibench::rotation_distance(a.linear(), b.linear()) / kDeg;
}
double trans_err_cm(const SE3& a, const SE3& b) {
  return (a.translation() - b.translation()).norm() * 100.0;
}

fs::path temp_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("calibench_ca_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

}  // namespace

TEST(CalibAnythingScore, MaximalWithinOneGridStepOfGroundTruth) {
  const Frame& f = scene();
  Prepared p = prepare(f, f.T_cam_lidar, 5 * kDeg, 0.3, gt_settings());
  const double step = 0.5 * kDeg;
  const std::vector<ca::Vec6> grid = ca::rotation_grid(4, step);
  std::vector<SE3> poses;
  for (const auto& v : grid) poses.push_back(ca::delta_transform(v) * f.T_cam_lidar);
  const std::vector<ca::Score> scores = p.scorer->evaluate_batch(poses);
  std::size_t best = 0;
  for (std::size_t k = 0; k < scores.size(); ++k) {
    ASSERT_TRUE(scores[k].valid) << k;
    if (scores[k].objective > scores[best].objective) best = k;
  }
  for (int a = 0; a < 3; ++a) EXPECT_LE(std::abs(grid[best][a]), step * 1.001) << "axis " << a;
}

TEST(CalibAnythingScore, FallsOffWithRotationAndTranslationError) {
  const Frame& f = scene();
  Prepared p = prepare(f, f.T_cam_lidar, 10 * kDeg, 1.0, gt_settings());
  const double at_gt = p.scorer->evaluate(f.T_cam_lidar).objective;
  for (int axis = 0; axis < 3; ++axis) {
    double previous = at_gt;
    for (double deg : {1.0, 3.0, 6.0}) {
      const double s = p.scorer->evaluate(rotate_about(f.T_cam_lidar, axis, deg * kDeg)).objective;
      EXPECT_LT(s, previous) << "axis " << axis << " at " << deg << " deg";
      previous = s;
    }
    previous = at_gt;
    for (double m : {0.1, 0.3, 0.8}) {
      const double s = p.scorer->evaluate(shift_along(f.T_cam_lidar, axis, m)).objective;
      EXPECT_LT(s, previous + 1e-3) << "axis " << axis << " at " << m << " m";
      previous = std::min(previous, s);
    }
    EXPECT_LT(p.scorer->evaluate(shift_along(f.T_cam_lidar, axis, 0.8)).objective, at_gt - 0.005)
        << "axis " << axis;
  }
}

TEST(CalibAnythingScore, FastEvaluationEqualsDirectEvaluation) {
  const Frame& f = scene();
  for (int variant = 0; variant < 4; ++variant) {
    // The three forms with the defaults (segment term nmi, coverage on), and the paper's score.
    ca::CalibAnythingSettings s = variant == 3 ? ca::paper_settings() : gt_settings();
    s.masks = ca::MaskSource::kGroundTruth;
    s.score.form = variant == 1 ? ca::ScoreForm::kCode
                   : variant == 2 ? ca::ScoreForm::kBalanced
                                  : ca::ScoreForm::kPaper;
    Prepared p = prepare(f, f.T_cam_lidar, 5 * kDeg, 0.5, s);
    const calibench::DecalibrationSampler sampler(calibench::DecalibRange::from_deg_m(5, 0.5),
                                                  calibench::DecalibProtocol::kUniformPerAxis, 7);
    int valid = 0;
    for (int k = 0; k < 8; ++k) {
      const SE3 T = sampler.perturb(f.T_cam_lidar, k);
      const ca::Score fast = p.scorer->evaluate(T);
      const ca::Score direct = p.scorer->evaluate_direct(T);
      ASSERT_EQ(fast.valid, direct.valid) << k;
      EXPECT_EQ(fast.masks_scored, direct.masks_scored);
      EXPECT_EQ(fast.points_in_image, direct.points_in_image);
      if (fast.valid) {
        ++valid;
        EXPECT_NEAR(fast.value, direct.value, 1e-9) << k;
        EXPECT_NEAR(fast.normal, direct.normal, 1e-9) << k;
        EXPECT_NEAR(fast.cluster, direct.cluster, 1e-9) << k;
      }
    }
    EXPECT_GE(valid, 6);
  }
}

// score.coverage_exponent (issue 26): a frame's weighted score is scaled by
// min(1, scored / (tolerance * scored at T_init))^exponent. At T_init the factor is 1; a pose
// that loses points from the scored masks pays exactly that factor; the paper's score (exponent
// 0) is unchanged, and the two evaluators still agree.
TEST(CalibAnythingScore, CoverageFactorChargesThePointsAPoseLoses) {
  const Frame& f = scene();
  ca::CalibAnythingSettings paper = gt_settings();
  paper.score.coverage_exponent = 0.0;
  paper.score.min_scored_ratio = 1e-9;  // makes the paper scorer record scored_init too
  ca::CalibAnythingSettings cov = paper;
  cov.score.coverage_exponent = 2.0;
  cov.score.coverage_tolerance = 0.97;
  Prepared pp = prepare(f, f.T_cam_lidar, 15 * kDeg, 0.5, paper);
  Prepared pc = prepare(f, f.T_cam_lidar, 15 * kDeg, 0.5, cov);
  const std::size_t scored_init = pc.scorer->frames().front().scored_init;
  ASSERT_GT(scored_init, 0u);
  EXPECT_EQ(pp.scorer->frames().front().scored_init, scored_init);
  const ca::Score at_init = pc.scorer->evaluate(f.T_cam_lidar);
  EXPECT_DOUBLE_EQ(at_init.coverage, 1.0);
  EXPECT_DOUBLE_EQ(at_init.objective, pp.scorer->evaluate(f.T_cam_lidar).objective);
  int charged = 0;
  for (double deg : {4.0, 8.0, 15.0}) {
    for (int axis = 0; axis < 3; ++axis) {
      const SE3 T = rotate_about(f.T_cam_lidar, axis, deg * kDeg);
      const ca::Score a = pp.scorer->evaluate(T), b = pc.scorer->evaluate(T);
      ASSERT_EQ(a.valid, b.valid);
      if (!a.valid) continue;
      ASSERT_EQ(a.points_scored, b.points_scored);
      const double share = std::min(1.0, static_cast<double>(b.points_scored) /
                                             (0.97 * static_cast<double>(scored_init)));
      EXPECT_NEAR(b.coverage, share * share, 1e-12) << axis << " " << deg;
      EXPECT_NEAR(b.objective, a.objective * share * share, 1e-12) << axis << " " << deg;
      if (share < 1.0) ++charged;
      EXPECT_NEAR(pc.scorer->evaluate_direct(T).value, b.value, 1e-9);
    }
  }
  EXPECT_GE(charged, 2);  // 15 deg about x or z loses 4-17% of the scored points here
}

// segment_term: nmi on a hand-made frame: a 200 x 100 image split into two masks (left and
// right half), a grid of points on a wall 10 m ahead filling it. The paper's segment term is 1
// whenever every mask holds one 3D segment, also when one segment fills both; the normalised
// mutual information is 1 when the masks and segments determine each other, 0 when one
// segment fills both masks or when each mask holds both segments half and half (then the
// paper's term is 0.75).
TEST(CalibAnythingScore, MutualInformationSegmentTermTellsOneSegmentEverywhereFromAMatch) {
  calibench::CameraModel camera;
  camera.width = 200;
  camera.height = 100;
  camera.fx = camera.fy = 100.0;
  camera.cx = 99.5;
  camera.cy = 49.5;
  cv::Mat regions(100, 200, CV_32S, cv::Scalar(1));
  regions.colRange(100, 200).setTo(2);
  const ca::MaskSet masks = ca::masks_from_regions(regions);
  ASSERT_EQ(masks.size(), 2u);
  // segment_of(u, v): the 3D segment of the point that lands on pixel (u, v).
  auto frame_with = [&](const std::function<int(int, int)>& segment_of) {
    ca::PreparedCloud cloud;
    cloud.n_planes = 2;
    for (int v = 2; v < 96; v += 4)  // 24 rows, 50 columns
      for (int u = 2; u < 200; u += 4) {
        ca::LabelledPoint p;
        p.x = static_cast<float>((u - camera.cx) / camera.fx * 10.0);
        p.y = static_cast<float>((v - camera.cy) / camera.fy * 10.0);
        p.z = 10.0f;
        p.nz = 1.0f;
        p.intensity = 0.5f;
        p.segment = segment_of(u, v);
        cloud.points.push_back(p);
      }
    return cloud;
  };
  ca::ScoreSettings paper;
  paper.segment_term = ca::SegmentTerm::kPaper;
  paper.coverage_exponent = 0.0;
  paper.min_mask_pixels_cap = 100;
  ca::ScoreSettings nmi = paper;
  nmi.segment_term = ca::SegmentTerm::kNmi;
  const SE3 I = SE3::Identity();
  auto segment_terms = [&](const ca::PreparedCloud& cloud) {
    const ca::Scorer a({ca::make_score_frame(camera, masks, cloud, I, paper)}, paper, 1);
    const ca::Scorer b({ca::make_score_frame(camera, masks, cloud, I, nmi)}, nmi, 1);
    const ca::Score pa = a.evaluate(I), nb = b.evaluate(I), nd = b.evaluate_direct(I);
    EXPECT_TRUE(pa.valid && nb.valid && nd.valid);
    EXPECT_EQ(pa.masks_scored, 2);
    EXPECT_NEAR(nb.segment, nd.segment, 1e-12);  // the two evaluators agree
    return std::make_pair(pa.segment, nb.segment);
  };
  const auto match = segment_terms(frame_with([](int u, int) { return u < 100 ? 0 : 1; }));
  EXPECT_NEAR(match.first, 1.0, 1e-12);
  EXPECT_NEAR(match.second, 1.0, 1e-12);
  const auto flooded = segment_terms(frame_with([](int, int) { return 0; }));
  EXPECT_NEAR(flooded.first, 1.0, 1e-12);
  EXPECT_NEAR(flooded.second, 0.0, 1e-12);
  const auto mixed = segment_terms(frame_with([](int, int v) { return (v / 4) % 2; }));
  EXPECT_NEAR(mixed.first, 0.75, 1e-12);
  EXPECT_NEAR(mixed.second, 0.0, 1e-12);
}

TEST(CalibAnythingEndToEnd, GroundTruthMasksFromFiveDegreesThirtyCentimetres) {
  const Frame& f = scene();
  ca::CalibAnythingMethod method(small_schedule());
  const calibench::DecalibrationSampler sampler(calibench::DecalibRange::from_deg_m(5, 0.3),
                                                calibench::DecalibProtocol::kUniformPerAxis, 2026);
  for (std::uint64_t trial = 0; trial < 2; ++trial) {
    const SE3 T_init = sampler.perturb(f.T_cam_lidar, trial);
    calibench::methods::Context context;
    context.seed = trial;
    context.max_rotation_rad = 5 * kDeg;
    context.max_translation_m = 0.3;
    for (const Frame& extra : sequence()) context.extra_frames.push_back(&extra);
    const auto est = calibench::methods::run_method(method, f, T_init, context);
    ASSERT_TRUE(est.ok) << est.failure_reason;
    EXPECT_LT(rot_err_deg(est.T_est, f.T_cam_lidar), 1.0) << "trial " << trial;
    EXPECT_LT(trans_err_cm(est.T_est, f.T_cam_lidar), 10.0) << "trial " << trial;
    EXPECT_GT(est.diagnostics.at("score"), est.diagnostics.at("score_init"));
  }
}

TEST(CalibAnythingEndToEnd, SeededAndJointOverFrames) {
  const Frame& f = scene();
  ca::CalibAnythingSettings s = small_schedule();
  s.search.coarse_half_steps = 3;
  s.search.final_rotation_grid = false;
  ca::CalibAnythingMethod method(s);
  const calibench::DecalibrationSampler sampler(calibench::DecalibRange::from_deg_m(3, 0.2),
                                                calibench::DecalibProtocol::kUniformPerAxis, 5);
  const SE3 T_init = sampler.perturb(f.T_cam_lidar, 0);
  calibench::methods::Context context;
  context.seed = 11;
  context.max_rotation_rad = 3 * kDeg;
  context.max_translation_m = 0.2;
  context.extra_frames = {&sequence()[0]};
  const auto a = method.estimate(f, T_init, context);
  const auto b = method.estimate(f, T_init, context);
  ASSERT_TRUE(a.ok) << a.failure_reason;
  EXPECT_EQ(a.diagnostics.at("frames"), 2.0);
  EXPECT_TRUE(a.T_est.matrix() == b.T_est.matrix()) << "same seed, different result";
  EXPECT_LT(rot_err_deg(a.T_est, f.T_cam_lidar), 1.0);
  EXPECT_LT(trans_err_cm(a.T_est, f.T_cam_lidar), 15.0);
  // The thread count does not change the answer.
  ca::CalibAnythingSettings one_thread = s;
  one_thread.search.threads = 1;
  ca::CalibAnythingMethod single(one_thread);
  EXPECT_TRUE(single.estimate(f, T_init, context).T_est.matrix() == a.T_est.matrix());
}

// The coarse-to-fine schedule (a +-12 deg rotation grid, the best distinct hypotheses refined)
// on the analytic scene with its ground-truth masks, one frame, from 10 deg / 0.5 m uniform per
// axis with the range not told: it ends within 2 deg of the scene's extrinsic and closer than
// the start in rotation and translation.
TEST(CalibAnythingEndToEnd, CoarseToFineFromTenDegreesHalfAMetre) {
  const Frame& f = scene();
  ca::CalibAnythingSettings s = gt_settings();
  s.search.schedule = ca::Schedule::kCoarseToFine;
  s.search.c2f_keep = 3;
  s.search.c2f_samples = 200;
  ca::CalibAnythingMethod method(s);
  const calibench::DecalibrationSampler sampler(calibench::DecalibRange::from_deg_m(10, 0.5),
                                                calibench::DecalibProtocol::kUniformPerAxis, 2026);
  for (std::uint64_t trial = 0; trial < 2; ++trial) {
    const SE3 T_init = sampler.perturb(f.T_cam_lidar, trial);
    calibench::methods::Context context;
    context.seed = trial;
    const auto est = calibench::methods::run_method(method, f, T_init, context);
    ASSERT_TRUE(est.ok) << est.failure_reason;
    EXPECT_EQ(est.diagnostics.at("schedule"), 2.0);
    EXPECT_LT(rot_err_deg(est.T_est, f.T_cam_lidar), 2.0) << "trial " << trial;
    // One frame observes translation weakly (see README): closer than the start, in both.
    EXPECT_LT(trans_err_cm(est.T_est, f.T_cam_lidar), trans_err_cm(T_init, f.T_cam_lidar))
        << "trial " << trial;
    EXPECT_LT(rot_err_deg(est.T_est, f.T_cam_lidar), rot_err_deg(T_init, f.T_cam_lidar));
  }
}

TEST(CalibAnythingMasks, ReadsSamFolderWrittenByTheTest) {
  const fs::path dir = temp_dir("sam");
  fs::create_directories(dir / "000007");
  cv::Mat a = cv::Mat::zeros(20, 30, CV_8U), b = a.clone(), c = a.clone();
  a(cv::Rect(0, 0, 10, 10)).setTo(255);    // 100 px
  b(cv::Rect(5, 5, 10, 10)).setTo(255);    // overlaps a on 25 px
  c(cv::Rect(20, 10, 10, 10)).setTo(200);  // >= 128 counts as inside
  cv::imwrite((dir / "000007" / "0.png").string(), a);
  cv::imwrite((dir / "000007" / "10.png").string(), c);  // natural order: after 2.png
  cv::imwrite((dir / "000007" / "2.png").string(), b);
  std::ofstream(dir / "000007" / "metadata.csv") << "id,area\n";
  const auto lib = ca::SamMaskLibrary::load(dir);
  ASSERT_TRUE(lib->has("000007"));
  const ca::MaskSet set = lib->get("000007");
  ASSERT_EQ(set.size(), 3u);
  EXPECT_EQ(set.pixel_count, (std::vector<int>{100, 100, 100}));
  EXPECT_EQ(set.labels.type(), CV_8UC4);
  const cv::Vec4b overlap = set.labels.at<cv::Vec4b>(7, 7);
  EXPECT_EQ(overlap[0], 1);
  EXPECT_EQ(overlap[1], 2);
  EXPECT_EQ(overlap[2], 0);
  EXPECT_EQ(set.labels.at<cv::Vec4b>(15, 25)[0], 3);
  EXPECT_EQ(set.labels.at<cv::Vec4b>(19, 0)[0], 0);
  EXPECT_THROW(lib->get("000008"), calibench::Error);
  EXPECT_THROW(ca::SamMaskLibrary::load(dir / "missing"), calibench::DataError);
  fs::remove_all(dir);
}

TEST(CalibAnythingMasks, SamMethodConfiguredFromYamlCalibrates) {
  // The scene's instance masks written as SAM-style binary PNGs, read through `masks: sam`.
  const Frame& f = scene();
  const fs::path dir = temp_dir("sam_method");
  fs::create_directories(dir / f.id);
  double max_id = 0;
  cv::minMaxLoc(f.instance_mask, nullptr, &max_id);
  for (int id = 1; id <= static_cast<int>(max_id); ++id) {
    cv::Mat m = (f.instance_mask == id);
    if (cv::countNonZero(m) > 0)
      cv::imwrite((dir / f.id / (std::to_string(id) + ".png")).string(), m);
  }
  YAML::Node config;
  config["masks"] = "sam";
  config["sam_dir"] = dir.string();
  config["search"]["coarse_half_steps"] = 3;
  config["search"]["random_samples"] = 200;
  config["search"]["final_rotation_grid"] = false;
  calibench::methods::MethodRegistry registry;
  ca::register_calib_anything_method(registry);
  auto method = registry.create("calib-anything", config);
  fs::remove_all(dir);  // everything was read when the method was configured
  const SE3 T_init = rotate_about(shift_along(f.T_cam_lidar, 0, 0.1), 1, 2 * kDeg);
  calibench::methods::Context context;
  context.max_rotation_rad = 3 * kDeg;
  context.max_translation_m = 0.15;
  const auto est = calibench::methods::run_method(*method, f, T_init, context);
  ASSERT_TRUE(est.ok) << est.failure_reason;
  EXPECT_LT(rot_err_deg(est.T_est, f.T_cam_lidar), 1.0);
  EXPECT_LT(trans_err_cm(est.T_est, f.T_cam_lidar), 10.0);
}

TEST(CalibAnythingMasks, BuiltinSegmenterGivesObjectLevelRegions) {
  const Frame& f = scene();
  const ca::MaskSet set = ca::BuiltinSegmenterMasks(ca::SegmenterSettings{}).masks(f);
  EXPECT_GE(set.size(), 5u);
  EXPECT_LE(set.size(), 80u);  // object level, not a superpixel grid
}

TEST(CalibAnythingFailures, EachGivesARecordedFailure) {
  const Frame& good = scene();
  ca::CalibAnythingMethod method(small_schedule());
  calibench::methods::Context context;
  context.max_rotation_rad = 5 * kDeg;
  context.max_translation_m = 0.3;
  auto expect_failure = [&](const Frame& f, const std::string& needle) {
    const auto est = calibench::methods::run_method(method, f, f.T_cam_lidar, context);
    EXPECT_FALSE(est.ok);
    EXPECT_NE(est.failure_reason.find(needle), std::string::npos) << est.failure_reason;
  };
  Frame empty = good;
  empty.cloud.points.clear();
  expect_failure(empty, "can project into the image");
  Frame behind = good;  // every point behind the camera
  for (auto& p : behind.cloud.points) p.x = -std::abs(p.x) - 5.0f;
  expect_failure(behind, "can project into the image");
  Frame no_mask = good;
  no_mask.instance_mask = cv::Mat();
  expect_failure(no_mask, "no masks");
  Frame blank_mask = good;
  // A new buffer: assigning cv::Mat::zeros (an expression) would write into the mask this
  // copy shares with scene() and blank it for every later test.
  blank_mask.instance_mask = cv::Mat(good.instance_mask.size(), CV_16U, cv::Scalar(0));
  expect_failure(blank_mask, "gave no masks");
  Frame tiny_masks = good;  // masks too small to be scored
  tiny_masks.instance_mask = cv::Mat(good.instance_mask.size(), CV_16U, cv::Scalar(0));
  tiny_masks.instance_mask(cv::Rect(0, 0, 5, 5)).setTo(1);
  expect_failure(tiny_masks, "pixels a mask needs");
  Frame line = good;  // degenerate: every point on one line, so no normals and no planes
  for (std::size_t i = 0; i < line.cloud.points.size(); ++i) {
    line.cloud.points[i] = {10.0f + 0.001f * static_cast<float>(i % 3000), 0.0f, 0.0f, 0.5f};
  }
  const auto est_line = calibench::methods::run_method(method, line, line.T_cam_lidar, context);
  EXPECT_FALSE(est_line.ok);
  EXPECT_FALSE(est_line.failure_reason.empty());
  // Empty segments: no plane and no cluster may form.
  ca::CalibAnythingSettings no_seg = small_schedule();
  no_seg.preprocess.max_planes = 0;
  no_seg.preprocess.min_cluster_points = 1000000;
  no_seg.preprocess.max_cluster_points = 1000000;
  ca::CalibAnythingMethod no_seg_method(no_seg);
  const auto est_seg =
      calibench::methods::run_method(no_seg_method, good, good.T_cam_lidar, context);
  EXPECT_FALSE(est_seg.ok);
  EXPECT_NE(est_seg.failure_reason.find("no plane and no cluster"), std::string::npos)
      << est_seg.failure_reason;
  // A start so far off that no pose in the range projects into the masks.
  const SE3 away = rotate_about(good.T_cam_lidar, 1, 170 * kDeg);
  const auto est_away = calibench::methods::run_method(method, good, away, context);
  EXPECT_FALSE(est_away.ok);
  EXPECT_FALSE(est_away.failure_reason.empty());
}

TEST(CalibAnythingSettings, UnknownKeysAreRejectedAndSettingsRoundTrip) {
  YAML::Node bad;
  bad["search"]["coarse_steps"] = 3;
  EXPECT_THROW(ca::settings_from_yaml(bad), calibench::ConfigError);
  YAML::Node sam_without_dir;
  sam_without_dir["masks"] = "sam";
  EXPECT_THROW(ca::settings_from_yaml(sam_without_dir), calibench::ConfigError);
  YAML::Node ok;
  ok["masks"] = "gt";
  ok["score"]["form"] = "code";
  ok["search"]["schedule"] = "random-rounds";
  const ca::CalibAnythingSettings s = ca::settings_from_yaml(ok);
  EXPECT_EQ(s.masks, ca::MaskSource::kGroundTruth);
  EXPECT_EQ(s.score.form, ca::ScoreForm::kCode);
  const ca::CalibAnythingSettings again = ca::settings_from_yaml(ca::settings_to_yaml(s));
  EXPECT_EQ(again.search.schedule, ca::Schedule::kRandomRounds);
  EXPECT_EQ(again.score.code_weights.mask_count, s.score.code_weights.mask_count);
  // The options of issue 26 round-trip too.
  const ca::CalibAnythingSettings c = ca::settings_from_yaml(YAML::Load(
      "{score: {form: balanced, mask_weight: equal, balanced_weights: {cluster: 0.2}}, "
      "search: {schedule: coarse-to-fine, c2f_keep: 4}, "
      "segmenter: {algorithm: slic, region_size: 30, hierarchy_k: [400, 900]}}"));
  const ca::CalibAnythingSettings c2 = ca::settings_from_yaml(ca::settings_to_yaml(c));
  EXPECT_EQ(c2.score.form, ca::ScoreForm::kBalanced);
  EXPECT_EQ(c2.score.mask_weight, ca::MaskWeight::kEqual);
  EXPECT_EQ(c2.score.balanced_weights.cluster, 0.2);
  EXPECT_EQ(c2.search.schedule, ca::Schedule::kCoarseToFine);
  EXPECT_EQ(c2.search.c2f_keep, 4);
  EXPECT_EQ(c2.segmenter.algorithm, ca::SegmenterAlgorithm::kSlic);
  EXPECT_EQ(c2.segmenter.region_size, 30);
  EXPECT_EQ(c2.segmenter.hierarchy_k, (std::vector<double>{400, 900}));
  EXPECT_THROW(ca::settings_from_yaml(YAML::Load("{segmenter: {hierarchy_k: 3}}")),
               calibench::ConfigError);
  const ca::CalibAnythingSettings cv = ca::settings_from_yaml(
      YAML::Load("{score: {coverage_exponent: 1.5, coverage_tolerance: 0.8}}"));
  const ca::CalibAnythingSettings cv2 = ca::settings_from_yaml(ca::settings_to_yaml(cv));
  EXPECT_EQ(cv2.score.coverage_exponent, 1.5);
  EXPECT_EQ(cv2.score.coverage_tolerance, 0.8);
  EXPECT_EQ(ca::settings_from_yaml(ca::settings_to_yaml(ca::settings_from_yaml(
                YAML::Load("{score: {segment_term: nmi}}"))))
                .score.segment_term,
            ca::SegmentTerm::kNmi);
  EXPECT_THROW(ca::settings_from_yaml(YAML::Load("{score: {segment_term: mutual}}")),
               calibench::ConfigError);
  // Profiles: calibench by default; paper restores the paper's score and schedule, and a key
  // given explicitly wins over the profile wherever it stands.
  const ca::CalibAnythingSettings d = ca::settings_from_yaml(YAML::Node());
  EXPECT_EQ(d.profile, ca::Profile::kCalibench);
  EXPECT_EQ(d.score.segment_term, ca::SegmentTerm::kNmi);
  EXPECT_EQ(d.score.coverage_exponent, 1.0);
  EXPECT_EQ(d.search.schedule, ca::Schedule::kCoarseToFine);
  const ca::CalibAnythingSettings pp = ca::settings_from_yaml(YAML::Load("{profile: paper}"));
  EXPECT_EQ(pp.profile, ca::Profile::kPaper);
  EXPECT_EQ(pp.score.segment_term, ca::SegmentTerm::kPaper);
  EXPECT_EQ(pp.score.coverage_exponent, 0.0);
  EXPECT_EQ(pp.search.schedule, ca::Schedule::kPaper);
  const ca::CalibAnythingSettings mixed = ca::settings_from_yaml(
      YAML::Load("{search: {schedule: coarse-to-fine}, profile: paper, score: {form: code}}"));
  EXPECT_EQ(mixed.search.schedule, ca::Schedule::kCoarseToFine);
  EXPECT_EQ(mixed.score.segment_term, ca::SegmentTerm::kPaper);
  EXPECT_EQ(mixed.score.form, ca::ScoreForm::kCode);
  const ca::CalibAnythingSettings back = ca::settings_from_yaml(ca::settings_to_yaml(mixed));
  EXPECT_EQ(back.profile, ca::Profile::kPaper);
  EXPECT_EQ(back.search.schedule, ca::Schedule::kCoarseToFine);
  EXPECT_THROW(ca::settings_from_yaml(YAML::Load("{profile: sam}")), calibench::ConfigError);
  EXPECT_THROW(ca::settings_from_yaml(YAML::Load("{score: {coverage_tolerance: 0}}")),
               calibench::ConfigError);
  EXPECT_THROW(ca::settings_from_yaml(YAML::Load("{score: {coverage_exponent: -1}}")),
               calibench::ConfigError);
}

// Real KITTI object frames (same calibration): scored jointly with the built-in segmenter, no
// pose on a rotation grid (+-4 deg in 2 deg steps) or a translation grid (+-0.2 m in 0.1 m
// steps) around the KITTI calibration scores above it. (Each frame alone does not have this
// property: see the README's diagnosis.)
TEST(CalibAnythingRealKitti, JointScoreIsMaximalAtTheCalibration) {
  const fs::path root = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  ASSERT_TRUE(fs::exists(root)) << "missing the shared KITTI samples " << root
                                << " (README: ../shared/data, or CALIBENCH_SHARED)";
  const auto dataset = calibench::open_dataset(root);
  std::vector<Frame> frames;
  for (std::size_t k = 0; k < dataset->size(); ++k) frames.push_back(dataset->load(k));
  ASSERT_GE(frames.size(), 3u);
  std::vector<const Frame*> all;
  for (const Frame& f : frames) all.push_back(&f);
  const SE3& T_gt = frames[0].T_cam_lidar;
  // The built-in graph segmenter and the paper score (profile paper), as measured.
  ca::CalibAnythingSettings s = ca::paper_settings();
  s.segmenter.algorithm = ca::SegmenterAlgorithm::kGraph;
  const auto provider = ca::make_mask_provider(s);
  ca::Problem problem = ca::prepare_problem(all, T_gt, 5 * kDeg, 0.2, s, *provider);
  ASSERT_EQ(problem.failure, "");
  const ca::Scorer scorer(std::move(problem.frames), s.score);
  const ca::Score at_gt = scorer.evaluate(T_gt);
  ASSERT_TRUE(at_gt.valid);
  std::vector<SE3> poses;
  for (const auto& v : ca::rotation_grid(2, 2 * kDeg))
    poses.push_back(ca::delta_transform(v) * T_gt);
  for (int i = -2; i <= 2; ++i)
    for (int j = -2; j <= 2; ++j)
      for (int k = -2; k <= 2; ++k) {
        ca::Vec6 v = ca::Vec6::Zero();
        v << 0, 0, 0, 0.1 * i, 0.1 * j, 0.1 * k;
        poses.push_back(ca::delta_transform(v) * T_gt);
      }
  const std::vector<ca::Score> scores = scorer.evaluate_batch(poses);
  for (std::size_t k = 0; k < poses.size(); ++k) {
    if (!scores[k].valid) continue;
    EXPECT_LE(scores[k].objective, at_gt.objective + 1e-12)
        << "pose " << k << ": " << rot_err_deg(poses[k], T_gt) << " deg, "
        << trans_err_cm(poses[k], T_gt) << " cm";
  }
}

// --- Edge refinement (calibench's addition after the search, issue 26) ------------------------

// On the analytic scene (boxes: depth edges at their outlines, image edges at the same
// outlines) the contrast is highest at the truth among poses 1 deg or 5 cm off on each axis.
TEST(CalibAnythingEdgeRefine, ContrastIsHighestAtTheTruthOnTheTestScene) {
  const Frame& f = scene();
  const ca::EdgeRefineSettings s;
  const std::vector<ca::EdgeFrame> frames{ca::make_edge_frame(f, s)};
  ASSERT_GT(frames[0].edges.size(), 200u);
  const ca::EdgeScore at_gt = ca::edge_score(frames, f.T_cam_lidar, s.min_edge_points);
  ASSERT_TRUE(at_gt.valid);
  EXPECT_GT(at_gt.contrast, 0.1);
  for (int axis = 0; axis < 6; ++axis)
    for (double sign : {-1.0, 1.0}) {
      ca::Vec6 v = ca::Vec6::Zero();
      v[axis] = sign * (axis < 3 ? 1.0 * kDeg : 0.05);
      const ca::EdgeScore off =
          ca::edge_score(frames, ca::delta_transform(v) * f.T_cam_lidar, s.min_edge_points);
      ASSERT_TRUE(off.valid);
      EXPECT_LT(off.contrast, at_gt.contrast) << "axis " << axis << " sign " << sign;
    }
}

// From 1.9 deg off in rotation, the translation held, the refinement brings the rotation back.
TEST(CalibAnythingEdgeRefine, RefinesRotationWithoutDrifting) {
  const Frame& f = scene();
  ca::EdgeRefineSettings s;
  s.translation_range_m = 0.0;
  const std::vector<ca::EdgeFrame> frames{ca::make_edge_frame(f, s)};
  ca::Vec6 d;
  d << 1.2 * kDeg, -1.0 * kDeg, 1.2 * kDeg, 0.0, 0.0, 0.0;
  const SE3 start = ca::delta_transform(d) * f.T_cam_lidar;
  const ca::EdgeRefineResult r = ca::edge_refine(frames, start, s, 7);
  ASSERT_TRUE(r.start.valid && r.best.valid);
  EXPECT_GT(r.moves, 0);
  EXPECT_GT(r.best.contrast, r.start.contrast);
  const SE3 E = r.T * f.T_cam_lidar.inverse();
  EXPECT_LT(rot_err_deg(start, f.T_cam_lidar), 2.0);
  EXPECT_LT(rot_err_deg(r.T, f.T_cam_lidar), 0.7);
  EXPECT_LT(E.translation().norm(), 0.01) << E.translation().transpose();
  // Deterministic under the seed, for any thread count.
  const ca::EdgeRefineResult again = ca::edge_refine(frames, start, s, 7, nullptr, 1);
  EXPECT_TRUE(again.T.isApprox(r.T, 0.0));
  EXPECT_EQ(again.best.contrast, r.best.contrast);
}

// A scan with too few depth edges in view is no score (and no move), and the method records
// the refinement in its diagnostics.
TEST(CalibAnythingEdgeRefine, TooFewEdgesIsNoScoreAndTheMethodRecordsTheStage) {
  const Frame& f = scene();
  ca::EdgeRefineSettings s;
  s.min_edge_points = 1000000;
  const std::vector<ca::EdgeFrame> frames{ca::make_edge_frame(f, s)};
  const ca::EdgeRefineResult r = ca::edge_refine(frames, f.T_cam_lidar, s, 1);
  EXPECT_FALSE(r.start.valid);
  EXPECT_EQ(r.moves, 0);
  EXPECT_TRUE(r.T.isApprox(f.T_cam_lidar, 0.0));

  ca::CalibAnythingSettings cs = small_schedule();
  cs.edge_refine.enabled = true;
  ca::CalibAnythingMethod method(cs);
  calibench::methods::Context ctx;
  ctx.seed = 3;
  const calibench::methods::Estimate est =
      method.estimate(f, rotate_about(f.T_cam_lidar, 2, 2 * kDeg), ctx);
  ASSERT_TRUE(est.ok) << est.failure_reason;
  ASSERT_FALSE(est.stages.empty());
  EXPECT_EQ(est.stages.back().name, "edge-refine");
  EXPECT_EQ(est.diagnostics.at("edge_refine"), 1.0);
  EXPECT_GT(est.diagnostics.at("edge_contrast"), 0.0);
  EXPECT_LT(rot_err_deg(est.T_est, f.T_cam_lidar), 0.5);
}

TEST(CalibAnythingEdgeRefine, SettingsRoundTripAndBadValuesNameTheKey) {
  const ca::CalibAnythingSettings s = ca::settings_from_yaml(YAML::Load(
      "{edge_refine: {enabled: true, sigma_px: 2.5, hold_optical_axis: false, "
      "ring_elevations_deg: [2, 0, -2], rounds: 3}}"));
  EXPECT_TRUE(s.edge_refine.enabled);
  EXPECT_EQ(s.edge_refine.sigma_px, 2.5);
  EXPECT_FALSE(s.edge_refine.hold_optical_axis);
  EXPECT_EQ(s.edge_refine.ring_elevations_deg, (std::vector<double>{2, 0, -2}));
  const ca::CalibAnythingSettings back = ca::settings_from_yaml(ca::settings_to_yaml(s));
  EXPECT_TRUE(back.edge_refine.enabled);
  EXPECT_EQ(back.edge_refine.rounds, 3);
  EXPECT_EQ(back.edge_refine.ring_elevations_deg, s.edge_refine.ring_elevations_deg);
  EXPECT_FALSE(ca::paper_settings().edge_refine.enabled);
  for (const char* bad : {"{edge_refine: {sigma_px: 0}}", "{edge_refine: {samples: 0}}",
                          "{edge_refine: {canny_low: 200, canny_high: 100}}",
                          "{edge_refine: {colour: 1}}"}) {
    try {
      ca::settings_from_yaml(YAML::Load(bad));
      ADD_FAILURE() << bad << " was accepted";
    } catch (const calibench::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("edge_refine"), std::string::npos) << e.what();
    }
  }
}

// Real KITTI object frames, each alone: from the KITTI calibration turned by 1.9 deg (the
// translation exact, held), the refinement ends within half of that on every frame. (With the
// translation 10-30 cm off, as Calib-Anything's search leaves it on real frames, it does not:
// the rotation trades against the offset; methods/calib_anything/README.md.)
TEST(CalibAnythingRealKitti, EdgeRefinementTurnsBackTowardsTheCalibration) {
  const fs::path root = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  ASSERT_TRUE(fs::exists(root)) << "missing the shared KITTI samples " << root;
  const auto dataset = calibench::open_dataset(root);
  ca::EdgeRefineSettings s;
  s.translation_range_m = 0.0;
  for (std::size_t k = 0; k < dataset->size(); ++k) {
    const Frame f = dataset->load(k);
    const std::vector<ca::EdgeFrame> frames{ca::make_edge_frame(f, s)};
    ca::Vec6 d;
    d << -1.0 * kDeg, 1.2 * kDeg, 1.0 * kDeg, 0.0, 0.0, 0.0;
    const SE3 start = ca::delta_transform(d) * f.T_cam_lidar;
    const ca::EdgeRefineResult r = ca::edge_refine(frames, start, s, 5);
    EXPECT_LT(rot_err_deg(r.T, f.T_cam_lidar), 0.5 * rot_err_deg(start, f.T_cam_lidar)) << f.id;
  }
}
