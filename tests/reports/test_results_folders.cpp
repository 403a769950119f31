// Tests of the results folders a report reads: a missing folder, the records file read as the
// validator reads it, a running sweep and an empty folder giving partial reports, and two runs
// compared side by side.
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/reports/report.hpp"
#include "calibench/reports/results.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/summary.hpp"
#include "reports_fixtures.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace calibench;
using namespace calibench::test;

TEST(Report, MissingFolderIsAClearError) {
  reports::ReportSettings settings;
  settings.results_dir = fresh_dir("missing") / "no-such-sweep";
  settings.out_dir = fresh_dir("missing-out");
  try {
    reports::write_report(settings);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("no-such-sweep"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
}

TEST(Report, ReportAndValidatorReadRecordsFilesAlike) {
  // One reader of records.jsonl (validate::read_record_lines): the report and the validator
  // take the same records from a file whose last line was cut off, and refuse the same bad
  // line, naming it, when a complete line is not a record.
  const fs::path root = fresh_dir("record_lines");
  const fs::path sweep = make_sweep(root);
  const std::string records = slurp(sweep / "records.jsonl");
  std::vector<std::string> lines;
  std::stringstream ss(records);
  for (std::string l; std::getline(ss, l);) lines.push_back(l);
  ASSERT_GE(lines.size(), 4u);
  auto write_lines = [&](std::size_t bad, const std::string& text, bool cut_last) {
    std::string out;
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const std::string& l = i == bad ? text : lines[i];
      const bool last = i + 1 == lines.size();
      out += last && cut_last ? l.substr(0, l.size() / 2) : l + "\n";
    }
    write_file_atomic(sweep / "records.jsonl", out);
  };
  auto joined = [](const std::vector<std::string>& v) {
    std::string all;
    for (const auto& w : v) all += w + "\n";
    return all;
  };
  // The last line cut off: both skip it, the report names its line.
  write_lines(lines.size(), "", true);
  const auto from_validate = validate::read_records(sweep);
  const reports::ResultsFolder folder = reports::read_results_folder(sweep);
  EXPECT_EQ(from_validate.size(), lines.size() - 1);
  ASSERT_EQ(folder.records.size(), lines.size() - 1);
  std::set<std::string> keys_validate, keys_report;
  for (const auto& r : from_validate) keys_validate.insert(r.key);
  for (const auto& r : folder.records) keys_report.insert(r.at("key").get<std::string>());
  EXPECT_EQ(keys_validate, keys_report);
  const std::string cut_note = fmt::format("line {}: skipped an incomplete record", lines.size());
  EXPECT_NE(joined(folder.problems).find(cut_note), std::string::npos) << joined(folder.problems);
  // A complete line that does not parse, or parses to something other than a record object:
  // the validator throws DataError naming the file and line 2, and the report uses none of the
  // file's records and shows the same message.
  for (const std::string& bad : {std::string("{\"method\": \"identity\""), std::string("[1, 2]")}) {
    write_lines(1, bad, false);
    std::string message;
    try {
      validate::read_records(sweep);
      ADD_FAILURE() << "a bad line was read: " << bad;
    } catch (const DataError& e) {
      message = e.what();
    }
    EXPECT_NE(message.find("records.jsonl:2:"), std::string::npos) << message;
    const reports::ResultsFolder bad_folder = reports::read_results_folder(sweep);
    EXPECT_TRUE(bad_folder.records.empty()) << bad;
    EXPECT_TRUE(bad_folder.partial) << bad;
    EXPECT_NE(joined(bad_folder.problems).find(message), std::string::npos)
        << joined(bad_folder.problems);
  }
}

TEST(Report, RunningSweepGivesAPartialReportOfWhatIsComplete) {
  const fs::path root = fresh_dir("running");
  const fs::path sweep = make_sweep(root);
  // As if still running: complete = false, summary not yet written, the last record cut off.
  json manifest = json::parse(slurp(sweep / "manifest.json"));
  manifest["complete"] = false;
  manifest["finished_utc"] = nullptr;
  write_file_atomic(sweep / "manifest.json", manifest.dump(2));
  fs::remove(sweep / "summary.json");
  std::string records = slurp(sweep / "records.jsonl");
  std::vector<std::string> lines;
  std::stringstream ss(records);
  for (std::string l; std::getline(ss, l);) lines.push_back(l);
  const std::size_t keep = lines.size() / 2;
  std::string cut;
  for (std::size_t i = 0; i < keep; ++i) cut += lines[i] + "\n";
  cut += lines[keep].substr(0, lines[keep].size() / 2);  // half-written line
  write_file_atomic(sweep / "records.jsonl", cut);

  reports::ReportSettings settings;
  settings.results_dir = sweep;
  settings.out_dir = root / "report";
  const reports::ReportResult r = reports::write_report(settings);
  EXPECT_TRUE(r.partial);
  EXPECT_EQ(r.n_records, keep);
  std::string all;
  for (const auto& w : r.warnings) all += w + "\n";
  EXPECT_NE(all.find("still running"), std::string::npos) << all;
  EXPECT_NE(all.find("line cut off"), std::string::npos) << all;
  EXPECT_NE(all.find("recomputed"), std::string::npos) << all;
  const std::string html = slurp(r.html);
  EXPECT_NE(html.find("PARTIAL"), std::string::npos);
  EXPECT_NE(slurp(r.markdown).find("PARTIAL"), std::string::npos);
  // The recomputed statistics are the validator's over the complete records.
  const auto recs = validate::read_records(sweep);
  ASSERT_EQ(recs.size(), keep);
  const json expected = validate::to_json(validate::compute_summary(recs));
  const auto csv = read_csv(settings.out_dir / "tables" / "paper.csv");
  ASSERT_GE(csv.size(), 2u);
  const json* g = find_group(expected, "sim", column(csv[0], csv[1], "method"),
                             column(csv[0], csv[1], "range"));
  ASSERT_NE(g, nullptr);
  EXPECT_NEAR(cell(csv[0], csv[1], "sim_rot_median_deg"), (*g)["rot_deg"]["median"].get<double>(),
              1e-9);
}

TEST(Report, EmptyFolderStillGivesAPartialReport) {
  const fs::path root = fresh_dir("empty");
  fs::create_directories(root / "sweep");
  reports::ReportSettings settings;
  settings.results_dir = root / "sweep";
  settings.out_dir = root / "report";
  const reports::ReportResult r = reports::write_report(settings);
  EXPECT_TRUE(r.partial);
  EXPECT_EQ(r.n_records, 0u);
  std::string all;
  for (const auto& w : r.warnings) all += w + "\n";
  EXPECT_NE(all.find("manifest.json is missing"), std::string::npos) << all;
  EXPECT_NE(all.find("records.jsonl is missing"), std::string::npos) << all;
  const std::string html = slurp(r.html);
  for (const char* s : kSections)
    EXPECT_NE(html.find(std::string("id=\"") + s + "\""), std::string::npos) << s;
  for (const char* s : kDetails)
    EXPECT_NE(html.find(std::string("id=\"") + s + "\""), std::string::npos) << s;
}

TEST(Report, CompareTwoRunsSideBySide) {
  const fs::path root = fresh_dir("compare");
  const fs::path a = make_sweep(root / "a");
  const fs::path b = root / "b" / "sweep";
  fs::create_directories(b.parent_path());
  fs::copy(a, b, fs::copy_options::recursive);
  reports::ReportSettings settings;
  settings.results_dir = a;
  settings.compare_dirs = {b};
  settings.out_dir = root / "report";
  settings.visual_grid = false;
  const reports::ReportResult r = reports::write_report(settings);
  const auto csv = read_csv(settings.out_dir / "tables" / "paper.csv");
  EXPECT_EQ(csv.size(), 9u);  // 2 runs x 2 methods x 2 ranges + header
  EXPECT_EQ(csv[0][3], "run");
  EXPECT_NE(slurp(r.html).find("sweep-2"), std::string::npos);
}

