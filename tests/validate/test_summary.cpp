// Tests of the sweep summary from hand-made records: the conservative mean that counts failures
// at their initial error, per-stage statistics in run order, and the initial errors of the
// successful trials.
#include <gtest/gtest.h>

#include <optional>
#include <vector>

#include <fmt/format.h>

#include "calibench/validate/record.hpp"
#include "calibench/validate/summary.hpp"
#include "validate_fixtures.hpp"

namespace calibench::validate {
namespace {

TEST(Summary, ConservativeMeanCountsFailuresAtTheirInitialError) {
  std::vector<TrialRecord> records;
  const double final_rot[4] = {1.0, 2.0, 3.0, 0.0}, final_trans[4] = {10, 20, 30, 0};
  for (int i = 0; i < 4; ++i) {
    TrialRecord r;
    r.key = fmt::format("d|{}|m|10deg/0.5m|uniform|-|0", i);
    r.dataset = "d";
    r.domain = "sim";
    r.method = "m";
    r.range = "10deg/0.5m";
    r.protocol = "uniform";
    r.rot_err_deg = final_rot[i];
    r.trans_err_cm = final_trans[i];
    r.init_rot_err_deg = 8.0;
    r.init_trans_err_cm = 40.0;
    r.ok = i < 3;  // the fourth failed: it counts with its initial 8 deg / 40 cm
    records.push_back(r);
  }
  const Summary s = compute_summary(records);
  ASSERT_EQ(s.groups.size(), 1u);
  const GroupSummary& g = s.groups[0];
  EXPECT_EQ(g.n_failed, 1u);
  EXPECT_NEAR(g.failure_rate(), 0.25, 1e-12);
  EXPECT_NEAR(g.rot_deg.mean, 2.0, 1e-12);  // successes only
  EXPECT_NEAR(g.trans_cm.mean, 20.0, 1e-12);
  EXPECT_NEAR(g.rot_deg_conservative.mean, (1 + 2 + 3 + 8) / 4.0, 1e-12);
  EXPECT_NEAR(g.trans_cm_conservative.mean, (10 + 20 + 30 + 40) / 4.0, 1e-12);
  const nlohmann::json j = to_json(s);
  EXPECT_NEAR(j["groups"][0]["failure_rate"].get<double>(), 0.25, 1e-12);
  EXPECT_NEAR(j["groups"][0]["trans_cm_conservative"]["mean"].get<double>(), 25.0, 1e-12);
}

// Per-stage statistics of a ladder, and initial errors of the successful trials alone, from
// hand-made records whose medians are known.
TEST(Summary, StagesInRunOrderAndInitialErrorsOfTheSuccessfulTrials) {
  std::vector<TrialRecord> records;
  for (int i = 0; i < 5; ++i) {
    TrialRecord r;
    r.key = fmt::format("d|{:06d}|ladder|20deg/1.5m|uniform|-|0", i);
    r.dataset = "d";
    r.domain = "sim";
    r.method = "ladder";
    r.range = "20deg/1.5m";
    r.protocol = "uniform";
    r.init_rot_err_deg = 10.0 + i;    // 10 .. 14
    r.init_trans_err_cm = 100.0 + i;  // 100 .. 104
    r.ok = i != 4;                    // the largest initial error fails
    r.rot_err_deg = 1.0 + i;
    r.trans_err_cm = 20.0 + i;
    // Stage names deliberately not in alphabetical order: the summary keeps the run order.
    r.stages = {{"stage1-20deg/1.5m", 0.1, 3.0 + i, 50.0 + 2 * i, 50.0 + 2 * i, std::nullopt},
                {"stage0-late", 0.2, 1.0 + i, 20.0 + i, 20.0 + i, std::nullopt}};
    records.push_back(r);
  }
  const Summary summary = compute_summary(records);
  ASSERT_EQ(summary.groups.size(), 1u);
  const GroupSummary& g = summary.groups[0];
  EXPECT_EQ(g.n, 5u);
  EXPECT_EQ(g.n_failed, 1u);
  EXPECT_DOUBLE_EQ(g.init_rot_deg.median, 12.0);     // all five trials
  EXPECT_DOUBLE_EQ(g.init_rot_deg_ok.median, 11.5);  // 10 .. 13
  EXPECT_DOUBLE_EQ(g.init_trans_cm_ok.median, 101.5);
  EXPECT_DOUBLE_EQ(g.rot_deg.median, 2.5);
  ASSERT_EQ(g.stages.size(), 2u);
  EXPECT_EQ(g.stages[0].name, "stage1-20deg/1.5m");
  EXPECT_EQ(g.stages[1].name, "stage0-late");
  EXPECT_EQ(g.stages[0].rot_deg.n, 4u);
  EXPECT_DOUBLE_EQ(g.stages[0].rot_deg.median, 4.5);    // 3, 4, 5, 6
  EXPECT_DOUBLE_EQ(g.stages[0].trans_cm.median, 53.0);  // 50, 52, 54, 56
  EXPECT_DOUBLE_EQ(g.stages[1].trans_cm.mean, 21.5);
  EXPECT_DOUBLE_EQ(g.stages[1].seconds.median, 0.2);
  const nlohmann::json j = to_json(summary);
  const auto& jg = j["groups"][0];
  ASSERT_EQ(jg["stages"].size(), 2u);
  EXPECT_EQ(jg["stages"][1]["name"], "stage0-late");
  EXPECT_DOUBLE_EQ(jg["stages"][0]["rot_deg"]["median"].get<double>(), 4.5);
  EXPECT_DOUBLE_EQ(jg["init_trans_cm_ok"]["median"].get<double>(), 101.5);
  // A single-stage method has no stage list.
  for (auto& r : records) r.stages.clear();
  EXPECT_TRUE(compute_summary(records).groups[0].stages.empty());
}

}  // namespace
}  // namespace calibench::validate
