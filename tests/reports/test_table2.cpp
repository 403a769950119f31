// Tests of the report's first table, the seed study's Table 2 with calibench's numbers beside it:
// its figures against the summary, records of an older metric recomputed, and a start outside
// the trained range and the settings profile said on the row.
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "calibench/methods/reference.hpp"
#include "calibench/reports/report.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/summary.hpp"
#include "calibench/validate/sweep.hpp"
#include "reports_fixtures.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace calibench;
using namespace calibench::test;

namespace {

// A sweep laid out like the seed study's: identity at both ranges, a stand-in labelled
// "lccnet" (the perturbed oracle, 20% injected failures) at 25 deg / 1.5 m, another labelled
// "calib-anything" at 10 deg / 0.5 m that is told the range.
fs::path make_table2_sweep(const fs::path& root) {
  methods::register_reference_methods(methods::MethodRegistry::instance());
  const fs::path sim = write_synthetic_sequence(root / "synth");
  const std::string yaml =
      "seed: 11\ntrials_per_frame: 4\nprotocols: [uniform]\n"
      "datasets:\n  - {label: synth, domain: sim, path: " + sim.string() +
      "}\n  - {label: kitti, domain: real, path: " + kKitti.string() +
      "}\nmethods:\n"
      "  - {name: identity, ranges: [25deg/1.5m, 10deg/0.5m]}\n"
      "  - {name: perturbed-oracle, label: lccnet, ranges: [25deg/1.5m], settings: {rotation_deg: "
      "{distribution: halfnormal, sigma: 0.5}, translation_cm: {distribution: halfnormal, sigma: "
      "3}, failure_rate: 0.2}}\n"
      "  - {name: perturbed-oracle, label: calib-anything, ranges: [10deg/0.5m], knows_range: "
      "true}\n";
  validate::SweepSpec spec = validate::parse_sweep_spec(YAML::Load(yaml));
  validate::SweepSettings settings;
  settings.threads = 1;
  EXPECT_TRUE(validate::run_sweep(spec, root / "sweep", settings).complete);
  return root / "sweep";
}

const std::vector<std::string>* find_row(const std::vector<std::vector<std::string>>& csv,
                                         const std::string& method, const std::string& range) {
  for (std::size_t i = 1; i < csv.size(); ++i)
    if (column(csv[0], csv[i], "method") == method && column(csv[0], csv[i], "range") == range)
      return &csv[i];
  return nullptr;
}

}  // namespace

TEST(Report, FirstTableIsTheSeedStudysTable2WithCalibenchBesideIt) {
  const fs::path root = fresh_dir("table2");
  const fs::path sweep = make_table2_sweep(root);
  reports::ReportSettings settings;
  settings.results_dir = sweep;
  settings.out_dir = root / "report";
  const reports::ReportResult r = reports::write_report(settings);
  EXPECT_FALSE(r.partial) << (r.warnings.empty() ? "" : r.warnings.front());
  const std::string html = slurp(r.html);
  // Table 2 comes first, and the metric definitions are stated once, at the top.
  const std::size_t t2 = html.find("id=\"tbl-table2\"");
  ASSERT_NE(t2, std::string::npos);
  EXPECT_LT(t2, html.find("id=\"tbl-paper\""));
  EXPECT_NE(html.find("translation error = |t(E)|"), std::string::npos);
  EXPECT_NE(slurp(r.markdown).find("|t(E)|"), std::string::npos);

  const json summary = validate::read_summary_json(sweep);
  const auto csv = read_csv(settings.out_dir / "tables" / "table2.csv");
  const auto& header = csv.at(0);
  const auto* lcc = find_row(csv, "lccnet", "25deg/1.5m");
  ASSERT_NE(lcc, nullptr);
  EXPECT_EQ(column(header, *lcc, "published_range"), "25deg/1.5m");
  EXPECT_DOUBLE_EQ(cell(header, *lcc, "published_trans_cm"), 0.297);
  EXPECT_DOUBLE_EQ(cell(header, *lcc, "published_rot_deg"), 0.017);
  EXPECT_EQ(column(header, *lcc, "rerun_range"), "25deg/1.5m");
  EXPECT_DOUBLE_EQ(cell(header, *lcc, "rerun_trans_cm"), 0.9588);
  EXPECT_DOUBLE_EQ(cell(header, *lcc, "rerun_rot_deg"), 0.0972);
  for (const std::string domain : {"sim", "real"}) {
    const json* g = find_group(summary, domain, "lccnet", "25deg/1.5m");
    ASSERT_NE(g, nullptr) << domain;
    EXPECT_NEAR(cell(header, *lcc, domain + "_trans_mean_cm"), (*g)["trans_cm"]["mean"].get<double>(),
                1e-9);
    EXPECT_NEAR(cell(header, *lcc, domain + "_trans_mean_cm_ci_lo"),
                (*g)["trans_cm"]["mean_ci"][0].get<double>(), 1e-9);
    EXPECT_NEAR(cell(header, *lcc, domain + "_rot_mean_deg"), (*g)["rot_deg"]["mean"].get<double>(),
                1e-9);
    EXPECT_NEAR(cell(header, *lcc, domain + "_failed_pct"),
                100.0 * (*g)["n_failed"].get<double>() / (*g)["n"].get<double>(), 1e-9);
    EXPECT_NEAR(cell(header, *lcc, domain + "_trans_conservative_mean_cm"),
                (*g)["trans_cm_conservative"]["mean"].get<double>(), 1e-9);
    // Failures counted at their initial error: the conservative mean is the larger.
    if ((*g)["n_failed"].get<int>() > 0) {
      EXPECT_GT(cell(header, *lcc, domain + "_trans_conservative_mean_cm"),
                cell(header, *lcc, domain + "_trans_mean_cm"));
    }
  }
  // The identity under the study's protocol: no literature for it, its own range on each row.
  const auto* id25 = find_row(csv, "identity", "25deg/1.5m");
  const auto* id10 = find_row(csv, "identity", "10deg/0.5m");
  ASSERT_NE(id25, nullptr);
  ASSERT_NE(id10, nullptr);
  EXPECT_EQ(column(header, *id25, "published_range"), "–");
  // calib-anything: the study's figures, and the row says that it was told the range.
  const auto* ca = find_row(csv, "calib-anything", "10deg/0.5m");
  ASSERT_NE(ca, nullptr);
  EXPECT_DOUBLE_EQ(cell(header, *ca, "rerun_trans_cm"), 26.0);
  EXPECT_NE(column(header, *ca, "note").find("knows_range"), std::string::npos);
  EXPECT_EQ(column(header, *lcc, "note").find("knows_range"), std::string::npos);
}

TEST(Report, RecordsOfAnOlderMetricAreRecomputedFromTheirPosesAndTheReportSaysSo) {
  const fs::path root = fresh_dir("metric_v1");
  const fs::path sweep = make_table2_sweep(root);
  const json current = validate::read_summary_json(sweep);
  // Rewrite the records as metrics version 1 wrote them: translation error |t_est - t_gt|.
  std::vector<json> records;
  {
    std::ifstream in(sweep / "records.jsonl");
    std::string line;
    while (std::getline(in, line))
      if (!line.empty()) records.push_back(json::parse(line));
  }
  {
    std::ofstream out(sweep / "records.jsonl", std::ios::trunc);
    for (json& r : records) {
      r.erase("metrics_version");
      r["trans_err_cm"] = r["trans_diff_cm"];
      r["init_trans_err_cm"] = r["init_trans_diff_cm"];
      r.erase("trans_diff_cm");
      r.erase("init_trans_diff_cm");
      out << r.dump() << "\n";
    }
  }
  fs::remove(sweep / "summary.json");
  reports::ReportSettings settings;
  settings.results_dir = sweep;
  settings.out_dir = root / "report";
  const reports::ReportResult r = reports::write_report(settings);
  bool said = false;
  for (const std::string& n : r.notes)
    said |= n.find("older calibench") != n.npos && n.find("recomputed") != n.npos;
  EXPECT_TRUE(said);
  EXPECT_NE(slurp(r.html).find("metrics version 1"), std::string::npos);
  // The recomputed figures are today's.
  const auto csv = read_csv(settings.out_dir / "tables" / "table2.csv");
  const auto* lcc = find_row(csv, "lccnet", "25deg/1.5m");
  ASSERT_NE(lcc, nullptr);
  const json* g = find_group(current, "sim", "lccnet", "25deg/1.5m");
  ASSERT_NE(g, nullptr);
  EXPECT_NEAR(cell(csv[0], *lcc, "sim_trans_mean_cm"), (*g)["trans_cm"]["mean"].get<double>(), 1e-9);
}

TEST(Report, AStartOutsideTheTrainedRangeIsSaidOnTheRow) {
  // The learned methods write the range their first stage was trained for; the stand-in
  // "lccnet" at 25 deg / 1.5 m is given a ladder trained from 20 deg / 1.5 m.
  const fs::path root = fresh_dir("trained_range");
  const fs::path sweep = make_table2_sweep(root);
  std::vector<json> records;
  {
    std::ifstream in(sweep / "records.jsonl");
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) records.push_back(json::parse(line));
  }
  {
    std::ofstream out(sweep / "records.jsonl", std::ios::trunc);
    for (json& r : records) {
      if (r["method"] == "lccnet") {
        r["diagnostics"]["trained_max_rotation_deg"] = 20.0;
        r["diagnostics"]["trained_max_translation_m"] = 1.5;
      }
      if (r["method"] == "calib-anything") {  // trained for more than it met: no note
        r["diagnostics"]["trained_max_rotation_deg"] = 20.0;
        r["diagnostics"]["trained_max_translation_m"] = 1.5;
      }
      out << r.dump() << "\n";
    }
  }
  reports::ReportSettings settings;
  settings.results_dir = sweep;
  settings.out_dir = root / "report";
  const reports::ReportResult r = reports::write_report(settings);
  const auto csv = read_csv(settings.out_dir / "tables" / "table2.csv");
  const auto* lcc = find_row(csv, "lccnet", "25deg/1.5m");
  const auto* ca = find_row(csv, "calib-anything", "10deg/0.5m");
  ASSERT_NE(lcc, nullptr);
  ASSERT_NE(ca, nullptr);
  EXPECT_NE(column(csv[0], *lcc, "note").find("outside the trained range"), std::string::npos)
      << column(csv[0], *lcc, "note");
  EXPECT_EQ(column(csv[0], *ca, "note").find("outside the trained range"), std::string::npos);
  // The headline marks the cell and explains the mark.
  const std::string html = slurp(r.html);
  EXPECT_NE(html.find("cm †</div>"), std::string::npos);
  EXPECT_NE(html.find("†: the start lies outside the range"), std::string::npos);
}


TEST(Report, TheSettingsProfileAMethodRanIsSaidOnTheRow) {
  // Calib-Anything's `profile:` (calibench by default, or paper) is named on the row when the
  // spec sets one, and so are its other settings. The stand-in takes no such keys, so the
  // manifest's spec is given them.
  const fs::path root = fresh_dir("profile");
  const fs::path sweep = make_table2_sweep(root);
  json manifest = json::parse(slurp(sweep / "manifest.json"));
  bool set = false;
  for (json& e : manifest["spec"]["methods"])
    if (e.value("label", std::string()) == "calib-anything") {
      e["settings"]["profile"] = "paper";
      e["settings"]["search"] = {{"schedule", "random-rounds"}};
      e["settings"]["threads"] = 2;  // where it ran, not what it computed: not said
      set = true;
    }
  ASSERT_TRUE(set);
  std::ofstream(sweep / "manifest.json", std::ios::trunc) << manifest.dump(2);
  reports::ReportSettings settings;
  settings.results_dir = sweep;
  settings.out_dir = root / "report";
  reports::write_report(settings);
  const auto csv = read_csv(settings.out_dir / "tables" / "table2.csv");
  const auto* ca = find_row(csv, "calib-anything", "10deg/0.5m");
  const auto* lcc = find_row(csv, "lccnet", "25deg/1.5m");
  ASSERT_NE(ca, nullptr);
  ASSERT_NE(lcc, nullptr);
  EXPECT_NE(column(csv[0], *ca, "note").find("settings profile: paper"), std::string::npos)
      << column(csv[0], *ca, "note");
  // Its other settings too, as the spec gave them, but not where it ran.
  EXPECT_NE(column(csv[0], *ca, "note").find("settings: {search: {schedule: random-rounds}}"),
            std::string::npos)
      << column(csv[0], *ca, "note");
  EXPECT_EQ(column(csv[0], *ca, "note").find("threads"), std::string::npos);
  EXPECT_EQ(column(csv[0], *lcc, "note").find("profile"), std::string::npos);
}
