// Tests of the published numbers the reports cite: every entry cites a listed source, the seed
// study's Table 2 exactly, and an unknown key is an error naming the line.
#include <cstddef>
#include <string>

#include <gtest/gtest.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/reports/published.hpp"
#include "reports_fixtures.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace calibench;
using namespace calibench::test;

TEST(Published, EveryEntryCitesAListedSource) {
  const reports::PublishedNumbers p = reports::read_published(reports::default_published_path());
  ASSERT_GE(p.entries.size(), 8u);
  for (const auto& e : p.entries) EXPECT_TRUE(p.sources.count(e.source)) << e.source;
  // The LCCNet paper's own range is its own row, with its own source.
  bool paper_row = false;
  for (const auto* e : p.for_method("lccnet", "published"))
    paper_row |= e->source == "lccnet-paper" && e->range == "20deg/1.5m";
  EXPECT_TRUE(paper_row);
}

TEST(Published, HoldsTheSeedStudysTable2Exactly) {
  // Karramreddy & Mitchell, Table 2: published range and t / r, re-run range and t / r.
  struct Row {
    const char* method;
    const char* published_range;
    double published_t, published_r;
    const char* rerun_range;
    double rerun_t, rerun_r;
  };
  const Row rows[] = {{"regnet", "20deg/1.5m", 6.0, 0.28, "25deg/1.5m", 83.0, 4.28},
                      {"calibnet", "20deg/0.2m", 4.34, 0.41, "25deg/1.5m", 4.99, 4.065},
                      {"lccnet", "25deg/1.5m", 0.297, 0.017, "25deg/1.5m", 0.9588, 0.0972},
                      {"calib-anything", "10deg/0.5m", 10.4, 0.168, "10deg/0.5m", 26.0, 0.77}};
  const reports::PublishedNumbers p = reports::read_published(reports::default_published_path());
  ASSERT_TRUE(p.sources.count(reports::kSeedStudySource));
  EXPECT_NE(p.sources.at(reports::kSeedStudySource).find("Karramreddy & Mitchell"),
            std::string::npos);
  std::size_t seed_rows = 0;
  for (const auto& e : p.entries) seed_rows += e.source == reports::kSeedStudySource ? 1 : 0;
  EXPECT_EQ(seed_rows, 8u) << "exactly the study's eight column pairs";
  for (const Row& row : rows) {
    const reports::PublishedEntry* pub = p.table2(row.method, "published");
    const reports::PublishedEntry* re = p.table2(row.method, "rerun");
    ASSERT_NE(pub, nullptr) << row.method;
    ASSERT_NE(re, nullptr) << row.method;
    EXPECT_EQ(pub->range, row.published_range) << row.method;
    EXPECT_DOUBLE_EQ(pub->trans_cm, row.published_t) << row.method;
    EXPECT_DOUBLE_EQ(pub->rot_deg, row.published_r) << row.method;
    EXPECT_EQ(re->range, row.rerun_range) << row.method;
    EXPECT_DOUBLE_EQ(re->trans_cm, row.rerun_t) << row.method;
    EXPECT_DOUBLE_EQ(re->rot_deg, row.rerun_r) << row.method;
  }
}

TEST(Published, UnknownKeyIsAnErrorNamingTheLine) {
  const fs::path d = fresh_dir("pub");
  write_file_atomic(d / "p.yaml",
                    "sources: {a: A}\nentries:\n  - {method: x, kind: published, range: 1deg/0.1m,"
                    " rot_deg: 1, trans_cm: 2, source: a, colour: red}\n");
  try {
    reports::read_published(d / "p.yaml");
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("colour"), std::string::npos) << e.what();
  }
}

