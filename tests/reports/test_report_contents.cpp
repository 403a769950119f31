// Tests of a report from a small sweep made here: every section, table numbers equal to the
// summary's, the stage table, figures that are valid PNG/SVG/JPEG, a headless browser loading
// every figure, the answer fitting one screen, and the zoomed crop of the overlays.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/reports/report.hpp"
#include "calibench/reports/results.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/summary.hpp"
#include "../../reports/src/overlays.hpp"
#include "reports_fixtures.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace calibench;
using namespace calibench::test;

namespace {

bool is_png(const fs::path& p) {
  const std::string s = slurp(p);
  return s.size() > 8 && s.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
}

bool is_svg(const fs::path& p) {
  const std::string s = slurp(p);
  const std::size_t root = s.find("<svg");
  return root != std::string::npos && s.find("</svg>") != std::string::npos &&
         s.find("xmlns=\"http://www.w3.org/2000/svg\"", root) != std::string::npos;
}

bool is_jpeg(const fs::path& p) {
  const std::string s = slurp(p);
  return s.size() > 3 && static_cast<unsigned char>(s[0]) == 0xFF &&
         static_cast<unsigned char>(s[1]) == 0xD8;
}

// The load-time checks the report's own script writes on <body data-check> (see report.cpp),
// from a headless Chromium of `width` x `height`.
json browser_check(const fs::path& html, const fs::path& work, int width, int height) {
  const std::string cmd =
      "timeout 120 /usr/bin/chromium --headless --no-sandbox --disable-gpu --disable-quic "
      "--no-first-run --disable-background-networking --disable-component-update "
      "--disable-sync --window-size=" +
      std::to_string(width) + "," + std::to_string(height) + " --user-data-dir=" +
      (work / "profile-check").string() + " --virtual-time-budget=10000 --dump-dom file://" +
      fs::absolute(html).string() + " > " + (work / "check.html").string() + " 2> " +
      (work / "check.log").string();
  if (std::system(cmd.c_str()) != 0) {
    ADD_FAILURE() << slurp(work / "check.log");
    return json::object();
  }
  const std::string text = slurp(work / "check.html");
  std::smatch m;
  if (!std::regex_search(text, m, std::regex("data-check=\"([^\"]*)\""))) {
    ADD_FAILURE() << "no data-check in " << text.substr(0, 300);
    return json::object();
  }
  return json::parse(std::regex_replace(std::string(m[1]), std::regex("&quot;"), "\""));
}

// The page has its four sections, with the details folded by default, and no URL that a
// browser would fetch: the only http:// allowed is the SVG namespace name.
void expect_sections_folded_and_offline(const std::string& html) {
  for (const char* s : kSections) {
    EXPECT_NE(html.find(std::string("<section class=\"report\" id=\"") + s + "\""),
              std::string::npos)
        << s;
  }
  for (const char* s : kDetails)
    EXPECT_NE(html.find(std::string("<details class=\"more\" id=\"") + s + "\">"),
              std::string::npos)
        << s;
  std::string without_namespaces = html;
  for (std::size_t at; (at = without_namespaces.find("http://www.w3.org/")) != std::string::npos;)
    without_namespaces.erase(at, 18);
  EXPECT_EQ(without_namespaces.find("http://"), std::string::npos)
      << "the report must not reference the network";
  EXPECT_EQ(html.find("https://"), std::string::npos)
      << "the report must not reference the network";
}

}  // namespace

TEST(Report, FromSweepHasEverySectionAndTheSummarysNumbers) {
  const fs::path root = fresh_dir("full");
  const fs::path sweep = make_sweep(root);
  reports::ReportSettings settings;
  settings.results_dir = sweep;
  settings.out_dir = root / "report";
  const reports::ReportResult r = reports::write_report(settings);
  EXPECT_FALSE(r.partial) << (r.warnings.empty() ? "" : r.warnings.front());
  EXPECT_TRUE(r.warnings.empty()) << r.warnings.front();
  ASSERT_TRUE(fs::exists(r.html));
  ASSERT_TRUE(fs::exists(r.markdown));
  const std::string html = slurp(r.html);
  expect_sections_folded_and_offline(html);
  EXPECT_EQ(r.sections.size(), 4u);
  EXPECT_EQ(html.find("PARTIAL"), std::string::npos);

  // Paper table: every number equals the summary's.
  const json summary = validate::read_summary_json(sweep);
  const auto csv = read_csv(settings.out_dir / "tables" / "paper.csv");
  ASSERT_GE(csv.size(), 5u);  // header + 2 methods x 2 ranges
  const auto& header = csv[0];
  std::size_t checked = 0;
  for (std::size_t i = 1; i < csv.size(); ++i) {
    const auto& row = csv[i];
    for (const std::string domain : {"sim", "real"}) {
      const json* g =
          find_group(summary, domain, column(header, row, "method"), column(header, row, "range"));
      ASSERT_NE(g, nullptr);
      EXPECT_EQ(cell(header, row, domain + "_n"), (*g)["n"].get<double>());
      EXPECT_NEAR(cell(header, row, domain + "_rot_mean_deg"),
                  (*g)["rot_deg"]["mean"].get<double>(), 1e-9);
      EXPECT_NEAR(cell(header, row, domain + "_rot_median_deg"),
                  (*g)["rot_deg"]["median"].get<double>(), 1e-9);
      EXPECT_NEAR(cell(header, row, domain + "_trans_mean_cm"),
                  (*g)["trans_cm"]["mean"].get<double>(), 1e-9);
      EXPECT_NEAR(cell(header, row, domain + "_trans_median_cm"),
                  (*g)["trans_cm"]["median"].get<double>(), 1e-9);
      EXPECT_NEAR(cell(header, row, domain + "_rot_mean_deg_ci_lo"),
                  (*g)["rot_deg"]["mean_ci"][0].get<double>(), 1e-9);
      EXPECT_NEAR(cell(header, row, domain + "_trans_median_cm_ci_hi"),
                  (*g)["trans_cm"]["median_ci"][1].get<double>(), 1e-9);
      ++checked;
    }
    if (column(header, row, "method") == "identity") {
      // identity returns T_init: its error is the initial decalibration, far from zero.
      EXPECT_GT(cell(header, row, "sim_rot_mean_deg"), 0.5);
    }
  }
  EXPECT_EQ(checked, 8u);
  // The HTML shows the same numbers (3 significant digits).
  const json* oracle = find_group(summary, "real", "perturbed-oracle", "10deg/0.5m");
  ASSERT_NE(oracle, nullptr);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", (*oracle)["trans_cm"]["mean"].get<double>());
  EXPECT_NE(html.find(buf), std::string::npos) << buf;

  // Gap and success tables carry the summary's rows.
  EXPECT_EQ(read_csv(settings.out_dir / "tables" / "gap.csv").size() - 1, summary["gaps"].size());
  const auto success = read_csv(settings.out_dir / "tables" / "success.csv");
  ASSERT_GE(success.size(), 2u);
  const json* g0 =
      find_group(summary, column(success[0], success[1], "domain"),
                 column(success[0], success[1], "method"), column(success[0], success[1], "range"));
  ASSERT_NE(g0, nullptr);
  EXPECT_NEAR(cell(success[0], success[1], "success_2deg/5cm"),
              100.0 * (*g0)["success"]["2deg/5cm"].get<double>(), 1e-9);
  // Rows are per dataset, and say which: no two rows of a per-group table share their key.
  for (const char* table : {"success.csv", "per_axis.csv", "runtime.csv"}) {
    const auto rows = read_csv(settings.out_dir / "tables" / table);
    std::set<std::string> keys;
    for (std::size_t i = 1; i < rows.size(); ++i) {
      const std::string key =
          column(rows[0], rows[i], "method") + "|" + column(rows[0], rows[i], "dataset") + "|" +
          column(rows[0], rows[i], "range") + "|" + column(rows[0], rows[i], "domain");
      EXPECT_TRUE(keys.insert(key).second) << table << ": " << key;
    }
    EXPECT_EQ(keys.count("identity|kitti|5deg/0.2m|real"), 1u) << table;
  }
  // Robustness rows: one per varied group.
  std::size_t varied = 0;
  for (const json& g : summary["groups"]) varied += g["varied_param"].is_null() ? 0 : 1;
  EXPECT_EQ(read_csv(settings.out_dir / "tables" / "robustness.csv").size() - 1, varied);
  EXPECT_GT(varied, 0u);

  // Figures: PNG and SVG for each, valid files; overlays are JPEGs.
  ASSERT_GE(r.figures.size(), 12u);
  for (const fs::path& f : r.figures) {
    ASSERT_TRUE(fs::exists(f)) << f;
    if (f.extension() == ".png")
      EXPECT_TRUE(is_png(f)) << f;
    else
      EXPECT_TRUE(is_svg(f)) << f;
  }
  // 2 domains x 2 methods x (T_init, T_est, T_gt), each full and zoomed; every method on the
  // same frame of each domain.
  EXPECT_EQ(r.overlay_images.size(), 24u);
  const std::string page = slurp(r.html);
  for (const char* heading : {"<h3>Synthetic data: ", "<h3>Real KITTI data: "}) {
    const std::size_t at = page.find(heading);
    EXPECT_NE(at, std::string::npos) << heading;
    EXPECT_EQ(page.find(heading, at + 1), std::string::npos) << heading << " twice";
  }
  for (const fs::path& f : r.overlay_images) EXPECT_TRUE(is_jpeg(f)) << f;
  EXPECT_NE(slurp(r.markdown).find("| Method |"), std::string::npos);
}

TEST(Report, StageTableComesFromTheSummaryAndOlderSummariesAreRecomputed) {
  // The oracle's records get two stages, "coarse" (twice the final error) and "fine" (the
  // final error); summary.json is made to look like one an older calibench wrote, without
  // per-stage statistics, so the report must recompute it and say so.
  const fs::path root = fresh_dir("stages");
  const fs::path sweep = make_sweep(root);
  std::vector<json> records;
  {
    std::ifstream in(sweep / "records.jsonl");
    std::string line;
    while (std::getline(in, line))
      if (!line.empty()) records.push_back(json::parse(line));
  }
  std::ofstream out(sweep / "records.jsonl", std::ios::trunc);
  for (json& r : records) {
    if (r["method"] == "perturbed-oracle" && r["ok"].get<bool>()) {
      const double rot = r["rot_err_deg"], trans = r["trans_err_cm"];
      r["stages"] = json::array(
          {{{"name", "coarse"},
            {"seconds", 0.5},
            {"rot_err_deg", 2 * rot},
            {"trans_err_cm", 2 * trans}},
           {{"name", "fine"}, {"seconds", 0.25}, {"rot_err_deg", rot}, {"trans_err_cm", trans}}});
    }
    out << r.dump() << "\n";
  }
  out.close();
  json old_summary = validate::read_summary_json(sweep);
  for (json& g : old_summary["groups"]) {
    g.erase("stages");
    g.erase("init_rot_deg_ok");
  }
  write_file_atomic(sweep / "summary.json", old_summary.dump());

  reports::ReportSettings settings;
  settings.results_dir = sweep;
  settings.out_dir = root / "report";
  const reports::ReportResult r = reports::write_report(settings);
  bool said_older = false;
  for (const std::string& n : r.notes) said_older |= n.find("older calibench") != n.npos;
  EXPECT_TRUE(said_older);
  EXPECT_FALSE(r.partial) << "an older summary format is recomputed, not a partial result";

  const validate::Summary expected = validate::summarize_folder(sweep);
  const auto csv = read_csv(settings.out_dir / "tables" / "stages.csv");
  ASSERT_GE(csv.size(), 2u);
  const auto& header = csv[0];
  std::size_t groups_checked = 0;
  for (const validate::GroupSummary& g : expected.groups) {
    if (g.method != "perturbed-oracle" || g.varied_param) continue;
    ASSERT_EQ(g.stages.size(), 2u);
    std::map<std::string, const std::vector<std::string>*> rows;
    for (std::size_t i = 1; i < csv.size(); ++i)
      if (column(header, csv[i], "dataset") == g.dataset &&
          column(header, csv[i], "range") == g.range)
        rows[column(header, csv[i], "stage")] = &csv[i];
    ASSERT_EQ(rows.size(), 3u) << g.dataset << " " << g.range;
    EXPECT_NEAR(cell(header, *rows["initial"], "rot_deg_median"), g.init_rot_deg_ok.median, 1e-9);
    EXPECT_NEAR(cell(header, *rows["fine"], "rot_deg_median"), g.rot_deg.median, 1e-9);
    EXPECT_NEAR(cell(header, *rows["fine"], "trans_cm_median"), g.trans_cm.median, 1e-9);
    EXPECT_NEAR(cell(header, *rows["coarse"], "trans_cm_median"), 2 * g.trans_cm.median, 1e-9);
    EXPECT_NEAR(cell(header, *rows["coarse"], "seconds_median"), 0.5, 1e-12);
    EXPECT_EQ(cell(header, *rows["fine"], "n"), static_cast<double>(g.n - g.n_failed));
    ++groups_checked;
  }
  EXPECT_EQ(groups_checked, 4u);  // synth and kitti x 2 ranges (kitti-noisy only varied)
  // The two-stage oracle gets the stage figures (median error against stage, stage 0 initial).
  for (const char* name : {"stages_rot_deg", "stages_trans_cm"}) {
    const fs::path png = settings.out_dir / "figures" / (std::string(name) + ".png");
    EXPECT_TRUE(is_png(png)) << png;
    EXPECT_TRUE(std::find(r.figures.begin(), r.figures.end(), png) != r.figures.end()) << png;
  }
  // identity has no stages: none of its groups appears.
  for (std::size_t i = 1; i < csv.size(); ++i)
    EXPECT_NE(column(header, csv[i], "method"), "identity");
}

TEST(Report, RendersInHeadlessChromium) {
  const fs::path chromium = "/usr/bin/chromium";
  if (!fs::exists(chromium)) GTEST_SKIP() << "Debian's chromium is not installed";
  const fs::path root = fresh_dir("browser");
  reports::ReportSettings settings;
  settings.results_dir = make_sweep(root);
  settings.out_dir = root / "report";
  const reports::ReportResult r = reports::write_report(settings);
  const std::string flags =
      " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run"
      " --disable-background-networking --disable-component-update --disable-sync"
      " --window-size=1400,3000 --user-data-dir=";
  const std::string url = "file://" + fs::absolute(r.html).string();
  const fs::path shot = root / "screenshot.png";
  const std::string shot_cmd = "timeout 120 " + chromium.string() + flags +
                               (root / "profile1").string() + " --screenshot=" + shot.string() +
                               " " + url + " > " + (root / "shot.log").string() + " 2>&1";
  ASSERT_EQ(std::system(shot_cmd.c_str()), 0) << slurp(root / "shot.log");
  EXPECT_TRUE(is_png(shot));
  const fs::path dom = root / "dom.html";
  const std::string dom_cmd = "timeout 120 " + chromium.string() + flags +
                              (root / "profile2").string() +
                              " --virtual-time-budget=10000 --dump-dom " + url + " > " +
                              dom.string() + " 2> " + (root / "dom.log").string();
  ASSERT_EQ(std::system(dom_cmd.c_str()), 0) << slurp(root / "dom.log");
  const std::string text = slurp(dom);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(text, m, std::regex("data-check=\"([^\"]*)\"")))
      << text.substr(0, 500);
  std::string attr = m[1];
  attr = std::regex_replace(attr, std::regex("&quot;"), "\"");
  const json check = json::parse(attr);
  const std::size_t n_png = static_cast<std::size_t>(
      std::count_if(r.figures.begin(), r.figures.end(),
                    [](const fs::path& p) { return p.extension() == ".png"; }));
  EXPECT_EQ(check["images"].get<std::size_t>(), n_png + r.overlay_images.size());
  EXPECT_EQ(check["failed"].get<int>(), 0) << check["failed_src"].dump();
  EXPECT_EQ(check["loaded"], check["images"]);
  EXPECT_EQ(check["sections"].get<int>(), 4);
  EXPECT_EQ(check["open_details"].get<int>(), 0) << "details are folded by default";
  for (const char* t : {"tbl-paper", "tbl-literature", "tbl-per_axis", "tbl-success", "tbl-gap",
                        "tbl-robustness", "tbl-runtime", "tbl-provenance"}) {
    ASSERT_TRUE(check["tables"].contains(t)) << t;
    EXPECT_GT(check["tables"][t].get<int>(), 0) << t;
  }
  EXPECT_EQ(check["tables"]["tbl-paper"].get<int>(), 4);
  // Keep the screenshot where a person can look at it.
  fs::copy_file(shot, fs::path(CALIBENCH_BINARY_DIR) / "report-screenshot.png",
                fs::copy_options::overwrite_existing);
}

TEST(Report, TheAnswerFitsOneScreenAndTheComparisonsArePictures) {
  if (!fs::exists("/usr/bin/chromium")) GTEST_SKIP() << "Debian's chromium is not installed";
  const fs::path root = fresh_dir("one_screen");
  const fs::path sweep = make_sweep(root);
  reports::ReportSettings settings;
  settings.results_dir = sweep;
  settings.out_dir = root / "report";
  const reports::ReportResult r = reports::write_report(settings);
  // The headline: one row per method, medians pooled per domain, ratios against identity.
  const auto csv = read_csv(settings.out_dir / "tables" / "headline.csv");
  ASSERT_EQ(csv.size(), 3u);  // header, identity, perturbed-oracle
  const auto& header = csv[0];
  const json pooled = reports::summarize_by_domain(
      reports::read_results_folder(sweep).records, json::parse(slurp(sweep / "manifest.json")));
  for (std::size_t i = 1; i < csv.size(); ++i) {
    const std::string method = column(header, csv[i], "method");
    for (const std::string domain : {"sim", "real"})
      for (const std::string range : {"5deg/0.2m", "10deg/0.5m"}) {
        const json* g = find_group(pooled, domain, method, range);
        const json* id = find_group(pooled, domain, "identity", range);
        ASSERT_NE(g, nullptr);
        ASSERT_NE(id, nullptr);
        const std::string p = domain + "_" + range;
        EXPECT_NEAR(cell(header, csv[i], p + "_rot_median_deg"),
                    (*g)["rot_deg"]["median"].get<double>(), 1e-9);
        EXPECT_NEAR(cell(header, csv[i], p + "_trans_median_cm_ci_hi"),
                    (*g)["trans_cm"]["median_ci"][1].get<double>(), 1e-9);
        EXPECT_NEAR(cell(header, csv[i], p + "_trans_ratio"),
                    (*g)["trans_cm"]["median"].get<double>() /
                        (*id)["trans_cm"]["median"].get<double>(),
                    1e-9);
        EXPECT_NEAR(cell(header, csv[i], p + "_failed_pct"),
                    100.0 * (*g)["n_failed"].get<double>() / (*g)["n"].get<double>(), 1e-9);
        if (method == "identity") {
          EXPECT_NEAR(cell(header, csv[i], p + "_rot_ratio"), 1.0, 1e-12);
        }
      }
  }
  // Pooling: the real domain holds both KITTI datasets' non-varied trials.
  const json* real_id = find_group(pooled, "real", "identity", "5deg/0.2m");
  ASSERT_NE(real_id, nullptr);
  EXPECT_EQ((*real_id)["n"].get<int>(), 3 * 3);  // kitti's 3 frames x 3 trials
  // summary.md in the page's order: the answer, the comparisons, the grid, the details.
  const std::string md = slurp(r.markdown);
  const std::size_t at_answer = md.find("## The answer");
  const std::size_t at_pictures = md.find("## Comparisons");
  const std::size_t at_grid = md.find("## Visual grid");
  const std::size_t at_details = md.find("## Details");
  const std::size_t at_table2 = md.find("### Table 2");
  ASSERT_NE(at_answer, std::string::npos);
  EXPECT_LT(at_answer, at_pictures);
  EXPECT_LT(at_pictures, at_grid);
  EXPECT_LT(at_grid, at_details);
  EXPECT_LT(at_details, at_table2);
  EXPECT_NE(md.find("](figures/success_heatmap.png)"), std::string::npos);
  // The comparison figures exist and are pictures.
  for (const char* f : {"success_heatmap", "gap_dots", "robust_range_noise_sigma_rot_deg"})
    EXPECT_TRUE(is_png(settings.out_dir / "figures" / (std::string(f) + ".png"))) << f;
  // In a 1,400 x 900 browser: no horizontal scroll, the headline table within the first 900 px
  // with one row per method, and every image loaded.
  const json check = browser_check(r.html, root, 1400, 900);
  ASSERT_TRUE(check.contains("scroll_width")) << check.dump();
  EXPECT_LE(check["scroll_width"].get<int>(), check["client_width"].get<int>());
  EXPECT_GT(check["headline_bottom"].get<double>(), 0.0);
  EXPECT_LE(check["headline_bottom"].get<double>(), 900.0);
  EXPECT_EQ(check["headline_rows"].get<int>(), 2);
  EXPECT_EQ(check["failed"].get<int>(), 0) << check["failed_src"].dump();
  EXPECT_EQ(check["loaded"], check["images"]);
  // No line of a headline cell is cut off by its column (the failed share once was).
  EXPECT_EQ(check["clipped"].get<int>(), 0) << check["clipped_text"].dump();
}

TEST(Report, TheZoomedCropFindsThePoleInFrontOfTheWall) {
  // A wall 20 m ahead and one pole 8 m ahead, both in the image as bright bars on grey: the crop
  // must hold the pole's left or right edge (depth edges on image edges), not a flat region.
  Frame frame;
  frame.camera = camera_preset("fixture");
  const int W = frame.camera.width, H = frame.camera.height;
  frame.image = cv::Mat(H, W, CV_8UC3, cv::Scalar(90, 90, 90));
  Mat3 R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;  // LiDAR (x fwd, y left, z up) -> camera
  frame.T_cam_lidar = make_transform(R, Vec3(0, 0, 0));
  const double pole_y = -1.5;  // 1.5 m to the right
  for (double y = -10; y < 10; y += 0.05)
    for (double z = -1.5; z < 3; z += 0.05)
      frame.cloud.points.push_back({20.0f, float(y), float(z), 0.5f});
  for (double y = pole_y - 0.15; y <= pole_y + 0.15; y += 0.02)
    for (double z = -1.5; z < 3; z += 0.02) frame.cloud.points.push_back({8.0f, float(y), float(z), 0.9f});
  // The pole's columns in the image, painted bright.
  const double u0 = frame.camera.cx + frame.camera.fx * (-(pole_y + 0.15)) / 8.0;
  const double u1 = frame.camera.cx + frame.camera.fx * (-(pole_y - 0.15)) / 8.0;
  cv::rectangle(frame.image, cv::Point(int(u0), 0), cv::Point(int(u1), H - 1),
                cv::Scalar(240, 240, 240), cv::FILLED);
  const cv::Rect crop =
      reports::find_edge_crop(frame, frame.T_cam_lidar, cv::Size(W / 5, H / 3));
  EXPECT_TRUE((crop.x <= u0 && u0 < crop.x + crop.width) || (crop.x <= u1 && u1 < crop.x + crop.width))
      << "crop x " << crop.x << "..." << crop.x + crop.width << ", pole " << u0 << "..." << u1;
  // The enlarged crop has the requested width.
  reports::OverlayStyle style;
  EXPECT_EQ(reports::draw_crop(frame, frame.T_cam_lidar, crop, 400, style).cols, 400);
}

