// Tests of sweep specs: paths taken from the spec's folder, per-method ranges, the shipped
// seed-table2 spec, and bad specs failing before any work.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <set>
#include <string>

#include "calibench/core/error.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/sweep.hpp"
#include "validate_fixtures.hpp"

namespace calibench::validate {
namespace {

TEST(Spec, WeightsPathsAreTakenFromTheSpecsFolderAndReferenceIsAName) {
  const SweepSpec spec = parse_sweep_spec(YAML::Load(R"(
ranges: [10deg/0.5m]
datasets: [{label: d, domain: sim, path: data}]
methods:
  - {name: lccnet, label: a, weights: reference}
  - {name: lccnet, label: b, settings: {weights: reference}}
  - {name: lccnet, label: c, weights: w/ladder.json}
  - {name: lccnet, label: d, settings: {weights: /abs/stage1.pt}}
)"),
                                          "/specs/sweep.yaml");
  ASSERT_EQ(spec.methods.size(), 4u);
  EXPECT_EQ(spec.methods[0].config["weights"].as<std::string>(), "reference");
  EXPECT_EQ(spec.methods[1].config["weights"].as<std::string>(), "reference");
  EXPECT_EQ(spec.methods[2].config["weights"].as<std::string>(), "/specs/w/ladder.json");
  EXPECT_EQ(spec.methods[3].config["weights"].as<std::string>(), "/abs/stage1.pt");
}

TEST(Spec, PerMethodRangesRunEachMethodAtItsOwnRanges) {
  const SweepSpec spec = spec_from(R"(
trials_per_frame: 3
protocols: [uniform]
datasets: [{label: d, domain: sim, path: "mem://p/2"}]
methods:
  - {name: identity, ranges: [25deg/1.5m, 10deg/0.5m]}
  - {name: perturbed-oracle, ranges: [10deg/0.5m]}
)");
  ASSERT_EQ(spec.ranges.size(), 2u);
  EXPECT_EQ(spec.ranges[0].label(), "25deg/1.5m");
  EXPECT_EQ(spec.ranges[1].label(), "10deg/0.5m");
  EXPECT_TRUE(spec.methods[0].runs_at(0));
  EXPECT_TRUE(spec.methods[0].runs_at(1));
  EXPECT_FALSE(spec.methods[1].runs_at(0));
  EXPECT_TRUE(spec.methods[1].runs_at(1));
  const fs::path out = temp_dir("method_ranges");
  SweepSettings settings;
  settings.threads = 1;
  ASSERT_TRUE(run_sweep(spec, out, settings, {}, open_memory).complete);
  std::map<std::string, std::set<std::string>> ranges_of;
  std::size_t n = 0;
  for (const auto& r : read_records(out)) {
    ranges_of[r.method].insert(r.range);
    ++n;
  }
  EXPECT_EQ(n, 2u * 3u * 3u);
  EXPECT_EQ(ranges_of["identity"], (std::set<std::string>{"25deg/1.5m", "10deg/0.5m"}));
  EXPECT_EQ(ranges_of["perturbed-oracle"], (std::set<std::string>{"10deg/0.5m"}));
  // Without top-level ranges, every method needs its own.
  EXPECT_THROW(spec_from("datasets: [{label: d, domain: sim, path: x}]\n"
                         "methods: [identity, {name: perturbed-oracle, ranges: [1deg/0.1m]}]\n"),
               ConfigError);
}

TEST(Spec, TheShippedSeedTable2SpecRunsTheStudysRanges) {
  const fs::path file = fs::path(CALIBENCH_SOURCE_DIR) / "validate/specs/seed-table2.yaml";
  const SweepSpec spec = load_sweep_spec(file);
  ASSERT_EQ(spec.protocols.size(), 1u);
  EXPECT_EQ(spec.protocols[0], DecalibProtocol::kUniformPerAxis);
  std::map<std::string, std::set<std::string>> ranges_of;
  for (const MethodSpec& m : spec.methods) {
    EXPECT_FALSE(m.knows_range) << m.label;
    for (std::size_t k = 0; k < spec.ranges.size(); ++k)
      if (m.runs_at(k)) ranges_of[m.name].insert(spec.ranges[k].label());
  }
  for (const char* learned : {"regnet", "calibnet", "lccnet"})
    EXPECT_EQ(ranges_of[learned], (std::set<std::string>{"25deg/1.5m"})) << learned;
  EXPECT_EQ(ranges_of["calib-anything"], (std::set<std::string>{"10deg/0.5m"}));
  EXPECT_EQ(ranges_of["identity"], (std::set<std::string>{"25deg/1.5m", "10deg/0.5m"}));
  std::set<std::string> domains;
  std::size_t frames = 0;
  for (const DatasetSpec& d : spec.datasets) {
    domains.insert(d.domain);
    if (d.domain == "sim") {
      ASSERT_FALSE(d.generate.is_null()) << d.label;
      frames += d.generate.value("frames", std::size_t{0});
    }
  }
  EXPECT_EQ(domains, (std::set<std::string>{"sim", "real"}));
  // Enough trials for a bootstrap CI of the mean: at least 100 sim trials per method.
  EXPECT_GE(frames * static_cast<std::size_t>(spec.trials_per_frame), 100u);
}

TEST(Sweep, BadSpecsFailBeforeAnyWork) {
  methods::register_builtin_methods();
  const fs::path out = temp_dir("bad") / "never";
  auto expect_config = [&](const std::string& yaml, const std::string& needle) {
    try {
      SweepSpec spec = parse_sweep_spec(YAML::Load(yaml), "bad.yaml");
      run_sweep(spec, out, {}, {}, open_memory);
      ADD_FAILURE() << "no error for: " << yaml;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(out)) << "work started for: " << yaml;
  };
  const std::string ok_tail =
      "datasets: [{label: d, domain: sim, path: \"mem://a/2\"}]\nmethods: [identity]\n";
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\"}]\n"
      "methods: [nonsense]\n",
      "unknown method 'nonsense'");
  expect_config("ranges: []\n" + ok_tail, "empty");
  expect_config("ranges: [0deg/0m]\n" + ok_tail, "empty");
  expect_config("ranges: [10deg/0.5m]\ntrials: 3\n" + ok_tail, "'trials': unknown key");
  expect_config("ranges: [10deg/0.5m]\nprotocols: [gaussian]\n" + ok_tail, "protocol");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"/no/such\"}]\n"
      "methods: [identity]\n",
      "/no/such");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\", "
      "frames: [5]}]\nmethods: [identity]\n",
      "frame index 5");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: moon, path: \"mem://a/2\"}]\n"
      "methods: [identity]\n",
      "sim or real");
  expect_config("ranges: [10deg/0.5m]\n" + ok_tail + "robustness: {parameter: fog, values: [1]}\n",
                "unknown robustness parameter 'fog'");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\"}]\n"
      "methods: [{name: perturbed-oracle, settings: {rotation_deg: {value: -1}}}]\n",
      "non-negative");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\"}]\n"
      "methods: [{name: identity, settings: {speed: 2}}]\n",
      "'speed': unknown key");
  expect_config("ranges: [10deg/0.5m]\nmethods: [identity]\n", "datasets");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\"}, "
      "{label: d, domain: real, path: \"mem://b/2\"}]\nmethods: [identity]\n",
      "used twice");
}

}  // namespace
}  // namespace calibench::validate
