// Tests of sweeps over in-memory and real KITTI datasets: the perturbed oracle and identity
// giving back known distributions, the range a method is told, interrupt and resume, shards,
// the summary's gaps and bins, joint frames, and the real KITTI calibration kept.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/methods/method.hpp"
#include "calibench/validate/metrics.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/stats.hpp"
#include "calibench/validate/summary.hpp"
#include "calibench/validate/sweep.hpp"
#include "validate_fixtures.hpp"

namespace calibench::validate {
namespace {

// Records without timing, for comparing runs.
std::vector<nlohmann::json> untimed(const std::vector<TrialRecord>& records) {
  std::vector<nlohmann::json> out;
  for (const auto& r : records) {
    nlohmann::json j = to_json(r);
    j.erase("seconds");
    for (auto& s : j["stages"]) s.erase("seconds");
    out.push_back(j);
  }
  return out;
}
nlohmann::json untimed(nlohmann::json summary) {
  for (auto& g : summary["groups"]) g.erase("seconds");
  summary.erase("provenance");
  return summary;
}

// --- sweeps ----------------------------------------------------------------------------

const char* kOracleSpec = R"(
seed: 5
trials_per_frame: 25
protocols: [uniform]
ranges: [10deg/0.5m]
datasets:
  - {label: mem-sim, domain: sim, path: "mem://a/20"}
methods:
  - name: perturbed-oracle
    settings:
      rotation_deg: {distribution: uniform, min: 0, max: 2}
      translation_cm: {distribution: halfnormal, sigma: 3}
      failure_rate: 0.1
)";

TEST(Sweep, PerturbedOracleGivesBackTheInjectedDistribution) {
  const fs::path out = temp_dir("oracle");
  SweepSettings settings;
  settings.threads = 2;
  const SweepResult r = run_sweep(spec_from(kOracleSpec), out, settings, {}, open_memory);
  ASSERT_TRUE(r.complete);
  ASSERT_EQ(r.n_expected, 500u);
  const Summary s = summarize_folder(out);
  ASSERT_EQ(s.groups.size(), 1u);
  const GroupSummary& g = s.groups[0];
  EXPECT_EQ(g.n, 500u);
  // Failures: Binomial(500, 0.1), mean 50, sd 6.7.
  EXPECT_NEAR(static_cast<double>(g.n_failed), 50.0, 27.0);
  const double n = static_cast<double>(g.rot_deg.n);
  // Rotation uniform on [0, 2] deg: mean = median = 1, p_q = 2q.
  EXPECT_LE(g.rot_deg.mean_ci.first, 1.0);
  EXPECT_GE(g.rot_deg.mean_ci.second, 1.0);
  EXPECT_LE(g.rot_deg.median_ci.first, 1.0);
  EXPECT_GE(g.rot_deg.median_ci.second, 1.0);
  // Quantiles within 4 asymptotic standard errors sqrt(q (1 - q) / n) / f(x_q).
  auto se = [&](double q, double density) { return 4 * std::sqrt(q * (1 - q) / n) / density; };
  EXPECT_NEAR(g.rot_deg.p5, 0.1, se(0.05, 0.5));
  EXPECT_NEAR(g.rot_deg.p25, 0.5, se(0.25, 0.5));
  EXPECT_NEAR(g.rot_deg.p75, 1.5, se(0.75, 0.5));
  EXPECT_NEAR(g.rot_deg.p95, 1.9, se(0.95, 0.5));
  EXPECT_LE(g.rot_deg.max, 2.0);
  // Translation half-normal, sigma 3 cm: mean sigma sqrt(2/pi), median 0.6745 sigma.
  const double sigma = 3.0;
  EXPECT_LE(g.trans_cm.mean_ci.first, sigma * std::sqrt(2 / M_PI));
  EXPECT_GE(g.trans_cm.mean_ci.second, sigma * std::sqrt(2 / M_PI));
  EXPECT_LE(g.trans_cm.median_ci.first, 0.67449 * sigma);
  EXPECT_GE(g.trans_cm.median_ci.second, 0.67449 * sigma);
  EXPECT_NEAR(g.trans_cm.rmse, sigma, 0.4);  // E[X^2] = sigma^2
  const double half_normal_pdf_at = [&] {
    const double x = 1.15035 * sigma;  // p75 of the half-normal
    return 2 * std::exp(-0.5 * x * x / (sigma * sigma)) / (sigma * std::sqrt(2 * M_PI));
  }();
  EXPECT_NEAR(g.trans_cm.p75, 1.15035 * sigma, se(0.75, half_normal_pdf_at));
  // Success at 1deg/2.5cm among all 500 (failures unsuccessful): 0.9 * 0.5 * P(|N| <= 2.5/3).
  const double p_trans = std::erf(2.5 / 3.0 / std::sqrt(2.0));
  const double expect = 0.9 * 0.5 * p_trans;
  ASSERT_EQ(g.success[0].first, "1deg/2.5cm");
  EXPECT_NEAR(g.success[0].second, expect, 4 * std::sqrt(expect * (1 - expect) / 500));
  // The written summary holds the same numbers.
  const nlohmann::json j = read_summary_json(out);
  EXPECT_NEAR(j["groups"][0]["rot_deg"]["median"].get<double>(), g.rot_deg.median, 1e-12);
  EXPECT_EQ(j["groups"][0]["n_failed"].get<std::size_t>(), g.n_failed);
}

TEST(Sweep, IdentityReproducesTheSamplerInitialErrorDistribution) {
  const fs::path out = temp_dir("identity");
  const SweepSpec spec = spec_from(R"(
seed: 9
trials_per_frame: 30
protocols: [uniform, magnitude, fixed]
ranges: [10deg/0.5m]
datasets: [{label: d, domain: sim, path: "mem://b/8"}]
methods: [identity, {name: perturbed-oracle, label: exact}]
)");
  SweepSettings settings;
  settings.threads = 2;
  ASSERT_TRUE(run_sweep(spec, out, settings, {}, open_memory).complete);
  const auto records = read_records(out);
  ASSERT_EQ(records.size(), 3u * 240u * 2u);
  const double R = 10.0, T = 50.0;  // deg, cm
  std::map<std::string, std::vector<double>> rot, tnorm, roll, pitch, yaw, x, y, z;
  std::map<std::string, SE3> init_by_input;
  for (const auto& r : records) {
    // Every method sees the same T_init for the same input.
    const std::string input = r.dataset + r.frame + r.range + r.protocol + std::to_string(r.trial);
    if (init_by_input.count(input)) {
      EXPECT_TRUE(init_by_input[input].isApprox(r.T_init, 1e-12)) << r.key;
    } else {
      init_by_input[input] = r.T_init;
    }
    EXPECT_NEAR(r.init_rot_err_deg, pose_errors(r.T_init, r.T_gt).rotation_deg, 1e-9);
    if (r.method == "exact") {
      EXPECT_NEAR(r.rot_err_deg, 0.0, 1e-9);
      EXPECT_NEAR(r.trans_err_cm, 0.0, 1e-9);
      continue;
    }
    EXPECT_DOUBLE_EQ(r.rot_err_deg, r.init_rot_err_deg);
    EXPECT_DOUBLE_EQ(r.trans_err_cm, r.init_trans_err_cm);
    const auto& a = r.axis_err;
    rot[r.protocol].push_back(r.rot_err_deg);
    tnorm[r.protocol].push_back(std::sqrt(a.x_cm * a.x_cm + a.y_cm * a.y_cm + a.z_cm * a.z_cm));
    roll[r.protocol].push_back(a.roll_deg);
    pitch[r.protocol].push_back(a.pitch_deg);
    yaw[r.protocol].push_back(a.yaw_deg);
    x[r.protocol].push_back(a.x_cm);
    y[r.protocol].push_back(a.y_cm);
    z[r.protocol].push_back(a.z_cm);
  }
  auto uniform_cdf = [](double lo, double hi) {
    return [lo, hi](double v) { return std::clamp((v - lo) / (hi - lo), 0.0, 1.0); };
  };
  // (a) uniform per axis: every Euler angle uniform in [-R, R], every axis in [-T, T].
  for (auto* sample : {&roll, &pitch, &yaw})
    EXPECT_GT(ks_one_sample((*sample)["uniform"], uniform_cdf(-R, R)).p_value, 0.001);
  for (auto* sample : {&x, &y, &z})
    EXPECT_GT(ks_one_sample((*sample)["uniform"], uniform_cdf(-T, T)).p_value, 0.001);
  // (b) magnitude then direction: angle uniform in [0, R], translation norm uniform in [0, T].
  EXPECT_GT(ks_one_sample(rot["magnitude"], uniform_cdf(0, R)).p_value, 0.001);
  EXPECT_GT(ks_one_sample(tnorm["magnitude"], uniform_cdf(0, T)).p_value, 0.001);
  // ... and not the per-axis law (a sanity check that the test can fail).
  EXPECT_LT(ks_one_sample(roll["magnitude"], uniform_cdf(-R, R)).p_value, 0.001);
  // (c) fixed magnitude: exactly R and T, and so are the recorded errors.
  for (double v : rot["fixed"]) EXPECT_NEAR(v, R, 1e-9);
  for (double v : tnorm["fixed"]) EXPECT_NEAR(v, T, 1e-9);
  for (const auto& r : records)
    if (r.method == "identity" && r.protocol == "fixed") {
      EXPECT_NEAR(r.rot_err_deg, R, 1e-9) << r.key;
      EXPECT_NEAR(r.trans_err_cm, T, 1e-9) << r.key;
    }
  // The summary's initial-error statistics agree with the records.
  for (const auto& g : summarize_folder(out).groups) {
    if (g.method != "identity") continue;
    EXPECT_NEAR(g.rot_deg.median, g.init_rot_deg.median, 1e-12);
    if (g.protocol == "fixed") {
      EXPECT_NEAR(g.rot_deg.mean, R, 1e-9);
    }
    if (g.protocol == "magnitude") {
      EXPECT_LE(g.rot_deg.mean_ci.first, R / 2);
      EXPECT_GE(g.rot_deg.mean_ci.second, R / 2);
    }
  }
}

// Reports in its diagnostics the decalibration range the context gave it.
class RangeProbe final : public methods::Method {
 public:
  std::string name() const override { return "range-probe"; }
  YAML::Node settings() const override { return YAML::Node(YAML::NodeType::Map); }
  methods::Estimate estimate(const Frame&, const SE3& T_init,
                             const methods::Context& context) override {
    methods::Estimate est;
    est.T_est = T_init;
    est.diagnostics["seen_rotation_rad"] = context.max_rotation_rad;
    est.diagnostics["seen_translation_m"] = context.max_translation_m;
    return est;
  }
};

TEST(Sweep, AMethodSeesTheRangeOnlyWhereTheSpecSaysSo) {
  methods::register_builtin_methods();
  auto& registry = methods::MethodRegistry::instance();
  if (!registry.has("range-probe"))
    registry.add("range-probe", "test: reports the range it sees",
                 [](const YAML::Node&) { return std::make_unique<RangeProbe>(); });
  const SweepSpec spec = spec_from(R"(
seed: 5
trials_per_frame: 2
ranges: [10deg/0.5m]
datasets: [{label: d, domain: sim, path: "mem://k/2"}]
methods:
  - range-probe
  - {name: range-probe, label: told, knows_range: true}
  - {name: range-probe, label: told-other, knows_range: true, ranges: [25deg/1.5m]}
)");
  EXPECT_FALSE(spec.methods[0].knows_range);
  EXPECT_TRUE(spec.methods[1].knows_range);
  const fs::path out = temp_dir("knows_range");
  SweepSettings settings;
  settings.threads = 1;
  ASSERT_TRUE(run_sweep(spec, out, settings, {}, open_memory).complete);
  const auto records = read_records(out);
  ASSERT_EQ(records.size(), 3u * 2u * 2u);
  for (const auto& r : records) {
    const double rot = r.diagnostics.at("seen_rotation_rad");
    const double trans = r.diagnostics.at("seen_translation_m");
    if (r.method == "range-probe") {
      EXPECT_EQ(rot, 0.0) << r.key;
      EXPECT_EQ(trans, 0.0) << r.key;
    } else {
      EXPECT_NEAR(rot, r.range_rot_deg * kDeg, 1e-12) << r.key;
      EXPECT_NEAR(trans, r.range_trans_m, 1e-12) << r.key;
      EXPECT_EQ(r.range, r.method == "told" ? "10deg/0.5m" : "25deg/1.5m") << r.key;
    }
  }
  // The manifest says which setting ran.
  const Manifest m = read_manifest(out);
  EXPECT_EQ(m.spec["methods"][0]["knows_range"], false);
  EXPECT_EQ(m.spec["methods"][1]["knows_range"], true);
}

const char* kSmallSpec = R"(
seed: 3
trials_per_frame: 3
protocols: [uniform, fixed]
ranges: [lccnet-ladder]
datasets:
  - {label: sim, domain: sim, path: "mem://s/4"}
  - {label: real, domain: real, path: "mem://r/3", frames: [0, 2]}
methods:
  - identity
  - name: perturbed-oracle
    settings: {rotation_deg: {distribution: gaussian3d, sigma: 0.5}, failure_rate: 0.2}
)";

TEST(Sweep, InterruptAndResumeEqualsUninterrupted) {
  const SweepSpec spec = spec_from(kSmallSpec);
  const fs::path whole = temp_dir("whole"), resumed = temp_dir("resumed");
  SweepSettings settings;
  settings.threads = 2;
  const SweepResult full = run_sweep(spec, whole, settings, {}, open_memory);
  ASSERT_TRUE(full.complete);
  EXPECT_EQ(full.n_expected, 6u * 5u * 2u * 3u * 2u);

  SweepSettings abort = settings;
  abort.abort_after_trials = 37;
  const SweepResult first = run_sweep(spec, resumed, abort, {}, open_memory);
  EXPECT_FALSE(first.complete);
  EXPECT_EQ(first.n_run, 37u);
  EXPECT_EQ(read_records(resumed).size(), 37u);
  EXPECT_FALSE(read_manifest(resumed).complete);
  // A second interruption, then a torn last line as a kill mid-write leaves it.
  const SweepResult second = run_sweep(spec, resumed, abort, {}, open_memory);
  EXPECT_EQ(second.n_skipped, 37u);
  append_line(resumed / "records.jsonl", "");
  { std::ofstream(resumed / "records.jsonl", std::ios::app) << "{\"key\": \"sim|0000"; }
  const SweepResult last = run_sweep(spec, resumed, settings, {}, open_memory);
  EXPECT_TRUE(last.complete);
  EXPECT_EQ(last.n_skipped, 74u);
  EXPECT_EQ(last.n_run, full.n_expected - 74u);
  EXPECT_TRUE(read_manifest(resumed).complete);
  EXPECT_EQ(untimed(read_records(resumed)), untimed(read_records(whole)));
  EXPECT_EQ(untimed(read_summary_json(resumed)), untimed(read_summary_json(whole)));
  // A rerun of a complete folder does nothing.
  EXPECT_EQ(run_sweep(spec, resumed, settings, {}, open_memory).n_run, 0u);
  // A folder of a different spec is refused.
  SweepSpec other = spec;
  other.seed = 4;
  EXPECT_THROW(run_sweep(other, resumed, settings, {}, open_memory), ConfigError);
}

TEST(Sweep, ShardsMergeIntoTheUnshardedResult) {
  const SweepSpec spec = spec_from(kSmallSpec);
  const fs::path whole = temp_dir("unsharded");
  SweepSettings settings;
  settings.threads = 1;
  ASSERT_TRUE(run_sweep(spec, whole, settings, {}, open_memory).complete);
  std::vector<fs::path> shards;
  std::size_t total = 0;
  for (int k = 3; k >= 1; --k) {  // any order
    SweepSettings s = settings;
    s.threads = 2;
    s.shard = Shard::parse(std::to_string(k) + "/3");
    shards.push_back(temp_dir("shard" + std::to_string(k)));
    const SweepResult r = run_sweep(spec, shards.back(), s, {}, open_memory);
    EXPECT_TRUE(r.complete);
    EXPECT_GT(r.n_expected, 0u);
    total += r.n_expected;
  }
  EXPECT_EQ(total, read_records(whole).size());
  // An incomplete set is refused, naming the missing shard (shards[2] is shard 1/3), unless
  // asked for: then it merges what is there and says it is incomplete.
  const fs::path partial = temp_dir("partial");
  try {
    merge_sweeps({shards[0], shards[1]}, partial);
    ADD_FAILURE() << "an incomplete set of shards was merged";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("shard 1/3 is missing"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(partial / "records.jsonl"));
  MergeSettings partial_ok;
  partial_ok.allow_incomplete = true;
  EXPECT_FALSE(merge_sweeps({shards[0], shards[1]}, partial, partial_ok).complete);
  // A folder the shard never wrote to is named; so is a set of another size than expected.
  try {
    merge_sweeps({shards[0], shards[1], temp_dir("never-started")}, partial);
    ADD_FAILURE() << "a set with a never-started shard was merged";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("never-started holds no shard"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("shard 1/3 is missing"), std::string::npos) << e.what();
  }
  MergeSettings four;
  four.expected_shards = 4;
  EXPECT_THROW(merge_sweeps(shards, temp_dir("four"), four), ConfigError);
  // An unfinished shard (stopped after 2 trials) is named with its count.
  {
    SweepSettings s = settings;
    s.shard = Shard::parse("2/3");
    s.abort_after_trials = 2;
    const fs::path cut = temp_dir("shard2-cut");
    ASSERT_FALSE(run_sweep(spec, cut, s, {}, open_memory).complete);
    try {
      merge_sweeps({shards[0], cut, shards[2]}, temp_dir("cut-merge"));
      ADD_FAILURE() << "a set with an unfinished shard was merged";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("shard 2/3 (" + cut.string() + ") is unfinished: 2 of"),
                std::string::npos)
          << e.what();
    }
  }
  const fs::path merged = temp_dir("merged");
  const MergeResult m = merge_sweeps(shards, merged);
  EXPECT_TRUE(m.complete);
  EXPECT_EQ(m.n_records, total);
  EXPECT_EQ(untimed(read_records(merged)), untimed(read_records(whole)));
  EXPECT_EQ(untimed(read_summary_json(merged)), untimed(read_summary_json(whole)));
  const Manifest mm = read_manifest(merged);
  EXPECT_TRUE(mm.complete);
  EXPECT_FALSE(mm.shard.has_value());
  EXPECT_EQ(mm.n_trials_expected, total);
  EXPECT_THROW(merge_sweeps({shards[0], shards[0]}, temp_dir("dup")), ConfigError);
  EXPECT_THROW(Shard::parse("4/3"), ConfigError);
  EXPECT_THROW(Shard::parse("0/3"), ConfigError);
}

TEST(Sweep, SummaryHasGapsForSimAndRealAndBinsByInitialError) {
  const fs::path out = temp_dir("gap");
  SweepSettings settings;
  settings.threads = 2;
  ASSERT_TRUE(run_sweep(spec_from(kSmallSpec), out, settings, {}, open_memory).complete);
  const Summary s = summarize_folder(out);
  // 2 datasets x 2 methods x 5 ranges x 2 protocols.
  EXPECT_EQ(s.groups.size(), 40u);
  // Gaps: 2 methods x 5 ranges x 2 protocols x 2 metrics.
  EXPECT_EQ(s.gaps.size(), 40u);
  for (const auto& g : s.groups) {
    EXPECT_EQ(g.n, g.dataset == "sim" ? 12u : 6u);
    std::size_t binned = 0;
    for (const auto& b : g.rot_by_init) binned += b.n;
    EXPECT_EQ(binned, g.n - g.n_failed);
    EXPECT_EQ(g.domain, g.dataset == "sim" ? "sim" : "real");
  }
}

// A method that reports which frames it was given, to check the validator's joint frames.
class FramesSeen final : public methods::Method {
 public:
  std::string name() const override { return "frames-seen"; }
  YAML::Node settings() const override { return YAML::Node(YAML::NodeType::Map); }
  methods::Estimate estimate(const Frame& frame, const SE3& T_init,
                             const methods::Context& context) override {
    methods::Estimate e;
    e.T_est = T_init;
    e.diagnostics["frame"] = static_cast<double>(frame.index);
    e.diagnostics["extra"] = static_cast<double>(context.extra_frames.size());
    for (std::size_t i = 0; i < context.extra_frames.size(); ++i)
      e.diagnostics[fmt::format("extra_{}", i)] =
          static_cast<double>(context.extra_frames[i]->index);
    return e;
  }
};

TEST(Sweep, JointFramesFillTheContextWithTheFollowingFrames) {
  methods::register_builtin_methods();
  methods::MethodRegistry::instance().add(
      "frames-seen", "test: reports its frames",
      [](const YAML::Node&) { return std::make_unique<FramesSeen>(); });
  const SweepSpec spec = spec_from(R"(
ranges: [2deg/0.1m]
datasets: [{label: s, domain: sim, path: "memseq://s/4"}]
methods: [{name: frames-seen, label: single}, {name: frames-seen, label: joint, joint_frames: 3}]
)");
  EXPECT_EQ(spec.methods[1].joint_frames, 3);
  EXPECT_EQ(spec_to_json(spec)["methods"][1]["joint_frames"], 3);
  const fs::path out = temp_dir("joint");
  ASSERT_TRUE(run_sweep(spec, out, {}, {}, open_memory).complete);
  const std::map<int, std::vector<int>> expected{
      {0, {1, 2}}, {1, {2, 3}}, {2, {3, 1}}, {3, {2, 1}}};
  std::size_t joint = 0;
  for (const auto& r : read_records(out)) {
    const int f = static_cast<int>(r.diagnostics.at("frame"));
    if (r.method == "single") {
      EXPECT_EQ(r.diagnostics.at("extra"), 0.0);
      continue;
    }
    ++joint;
    ASSERT_EQ(r.diagnostics.at("extra"), 2.0) << r.key;
    EXPECT_EQ(r.diagnostics.at("extra_0"), expected.at(f)[0]) << r.key;
    EXPECT_EQ(r.diagnostics.at("extra_1"), expected.at(f)[1]) << r.key;
  }
  EXPECT_EQ(joint, 4u);
  // Frames with different extrinsics cannot be fitted jointly: a clear error.
  const SweepSpec bad = spec_from(R"(
ranges: [2deg/0.1m]
datasets: [{label: s, domain: sim, path: "mem://s/3"}]
methods: [{name: frames-seen, joint_frames: 2}]
)");
  try {
    run_sweep(bad, temp_dir("joint_bad"), {}, {}, open_memory);
    ADD_FAILURE() << "joint frames with different extrinsics were accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("joint_frames"), std::string::npos) << e.what();
  }
  EXPECT_THROW(spec_from(R"(
ranges: [2deg/0.1m]
datasets: [{label: s, domain: sim, path: "memseq://s/3"}]
methods: [{name: frames-seen, joint_frames: 0}]
)"),
               ConfigError);
}

// --- real KITTI frames -----------------------------------------------------------------

TEST(Sweep, RealKittiObjectFramesKeepTheirCalibration) {
  const fs::path kitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  ASSERT_TRUE(fs::exists(kitti)) << "missing the shared KITTI samples " << kitti
                                 << " (README: ../shared/data, or CALIBENCH_SHARED)";
  methods::register_builtin_methods();
  const fs::path dir = temp_dir("kitti");
  write_file_atomic(dir / "spec.yaml",
                    "seed: 1\ntrials_per_frame: 2\nranges: [5deg/0.5m]\nprotocols: [fixed]\n"
                    "datasets: [{label: kitti, domain: real, path: " +
                        kitti.string() +
                        ", frames: {count: 2}}]\nmethods: [identity, perturbed-oracle]\n");
  const SweepSpec spec = load_sweep_spec(dir / "spec.yaml");
  SweepSettings settings;
  settings.threads = 2;
  ASSERT_TRUE(run_sweep(spec, dir / "out", settings).complete);
  const auto records = read_records(dir / "out");
  ASSERT_EQ(records.size(), 8u);
  const auto ds = open_dataset(kitti);
  for (const auto& r : records) {
    const auto calib = kitti::read_object_calib(kitti / "calib" / (r.frame + ".txt"));
    EXPECT_TRUE(r.T_gt.isApprox(calib.T_cam_lidar, 1e-9)) << r.key;
    // KITTI's Tr is orthonormal only to ~1e-7, yet the identity's errors under the fixed
    // protocol are exactly the range (E is formed with the general inverse of T_gt).
    EXPECT_NEAR(r.init_rot_err_deg, 5.0, 1e-9);
    EXPECT_NEAR(r.init_trans_err_cm, 50.0, 1e-9);
    if (r.method == "identity") {
      EXPECT_NEAR(r.rot_err_deg, 5.0, 1e-9);
      EXPECT_NEAR(r.trans_err_cm, 50.0, 1e-9);
    }
    if (r.method == "perturbed-oracle") {
      EXPECT_NEAR(r.rot_err_deg, 0.0, 1e-5);
    }
  }
}

TEST(Sweep, RealKittiObjectFramesCanBeFittedJointly) {
  // The object frames' calib files print one calibration with different digits (~3e-8 apart):
  // the same extrinsic, so a joint method may fit them together.
  const fs::path kitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  ASSERT_TRUE(fs::exists(kitti)) << "missing the shared KITTI samples " << kitti
                                 << " (README: ../shared/data, or CALIBENCH_SHARED)";
  methods::register_builtin_methods();
  const fs::path dir = temp_dir("kitti_joint");
  write_file_atomic(dir / "spec.yaml",
                    "ranges: [5deg/0.2m]\ndatasets: [{label: kitti, domain: "
                    "real, path: " +
                        kitti.string() + "}]\nmethods: [{name: identity, joint_frames: 3}]\n");
  ASSERT_TRUE(run_sweep(load_sweep_spec(dir / "spec.yaml"), dir / "out").complete);
  EXPECT_EQ(read_records(dir / "out").size(), 3u);
}

}  // namespace
}  // namespace calibench::validate
