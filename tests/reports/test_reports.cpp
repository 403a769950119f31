// Reports from a small sweep produced here: identity and perturbed-oracle on two synthetic
// frames written in the test and the three real KITTI frames, two ranges, plus a robustness
// axis. Checks every section, that table numbers equal the summary's, that figures are valid
// PNG/SVG, that a headless browser loads every figure, and the bad-input cases.
#include <array>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/methods/reference.hpp"
#include "calibench/reports/published.hpp"
#include "calibench/reports/report.hpp"
#include "calibench/reports/results.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/summary.hpp"
#include "calibench/validate/sweep.hpp"
#include "../../reports/src/overlays.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace calibench;

namespace {

const fs::path kKitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() /
                     ("calibench-test-reports-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A two-frame synthetic sequence: a ground plane, a wall and poles, with a KITTI-like rig.
fs::path write_synthetic_sequence(const fs::path& dir) {
  const CameraModel cam = camera_preset("fixture");
  kitti::Calibration calib;
  for (auto& P : calib.P) P = cam.P();
  Mat3 R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;  // LiDAR (x fwd, y left, z up) -> camera (x right, y down)
  calib.T_cam_lidar = make_transform(R, Vec3(0.0, -0.08, -0.27));
  OdometryWriter writer(dir, calib);
  for (std::size_t f = 0; f < 2; ++f) {
    PointCloud cloud;
    const double shift = 1.5 * static_cast<double>(f);
    for (double x = 3; x < 40; x += 0.25)
      for (double y = -12; y < 12; y += 0.25)
        cloud.points.push_back({float(x), float(y), -1.73f, 0.3f});
    for (double y = -8; y < 8; y += 0.1)
      for (double z = -1.7; z < 3; z += 0.1)
        cloud.points.push_back({float(22 - shift), float(y), float(z), 0.6f});
    for (double py : {-4.0, 3.0, 6.5})
      for (double z = -1.7; z < 2.5; z += 0.05)
        cloud.points.push_back({float(9 - shift), float(py), float(z), 0.9f});
    cv::Mat image(cam.height, cam.width, CV_8UC3, cv::Scalar(200, 170, 130));
    cv::rectangle(image, cv::Rect(0, cam.height / 2, cam.width, cam.height / 2),
                  cv::Scalar(90, 90, 90), cv::FILLED);
    writer.write_frame(f, image, cloud);
  }
  writer.write_metadata({0.0, 0.1}, {SE3::Identity(), SE3::Identity()});
  return dir;
}

std::string spec_yaml(const fs::path& sim_dir) {
  return "seed: 7\n"
         "trials_per_frame: 3\n"
         "protocols: [uniform]\n"
         "ranges: [5deg/0.2m, 10deg/0.5m]\n"
         "datasets:\n"
         "  - {label: synth, domain: sim, path: " +
         sim_dir.string() +
         "}\n"
         "  - {label: kitti, domain: real, path: " +
         kKitti.string() +
         "}\n"
         "  - {label: kitti-noisy, domain: real, path: " +
         kKitti.string() +
         ", frames: [0]}\n"
         "methods:\n"
         "  - {name: identity}\n"
         "  - {name: perturbed-oracle, settings: {rotation_deg: {distribution: halfnormal, sigma: "
         "0.5},\n"
         "     translation_cm: {distribution: halfnormal, sigma: 3}, failure_rate: 0.1}}\n"
         "success_thresholds: [1deg/2.5cm, 2deg/5cm]\n"
         "robustness: {parameter: range_noise_sigma, values: [0, 0.05], datasets: [kitti-noisy]}\n";
}

// A complete sweep in `root/sweep` (the datasets in root/synth).
fs::path make_sweep(const fs::path& root) {
  methods::register_reference_methods(methods::MethodRegistry::instance());
  const fs::path sim = write_synthetic_sequence(root / "synth");
  validate::SweepSpec spec = validate::parse_sweep_spec(YAML::Load(spec_yaml(sim)));
  validate::SweepSettings settings;
  settings.threads = 1;
  const validate::SweepResult r = validate::run_sweep(spec, root / "sweep", settings);
  EXPECT_TRUE(r.complete);
  return root / "sweep";
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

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

std::vector<std::vector<std::string>> read_csv(const fs::path& p) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string cell;
    bool quoted = false;
    for (char c : line) {
      if (c == '"')
        quoted = !quoted;
      else if (c == ',' && !quoted) {
        cells.push_back(cell);
        cell.clear();
      } else
        cell += c;
    }
    cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

double cell(const std::vector<std::string>& header, const std::vector<std::string>& row,
            const std::string& name) {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return row.at(i).empty() ? std::nan("") : std::stod(row.at(i));
  ADD_FAILURE() << "no column " << name;
  return std::nan("");
}

std::string column(const std::vector<std::string>& header, const std::vector<std::string>& row,
                   const std::string& name) {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return row.at(i);
  return {};
}

const json* find_group(const json& summary, const std::string& domain, const std::string& method,
                       const std::string& range) {
  for (const json& g : summary["groups"]) {
    if (g["domain"] == domain && g["method"] == method && g["range"] == range &&
        g["varied_param"].is_null())
      return &g;
  }
  return nullptr;
}

// The report's four sections, and the folded blocks of its details section.
const char* kSections[] = {"answer", "pictures", "grid", "details"};
const char* kDetails[] = {"paper", "distributions", "axes", "gap", "robustness", "runtime",
                          "provenance"};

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

}  // namespace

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
  for (const char* s : kSections) {
    EXPECT_NE(html.find(std::string("<section class=\"report\" id=\"") + s + "\""),
              std::string::npos)
        << s;
  }
  // The details are folded by default.
  for (const char* s : kDetails)
    EXPECT_NE(html.find(std::string("<details class=\"more\" id=\"") + s + "\">"),
              std::string::npos)
        << s;
  EXPECT_EQ(r.sections.size(), 4u);
  EXPECT_EQ(html.find("PARTIAL"), std::string::npos);
  // No URL that a browser would fetch: the only http:// allowed is the SVG namespace name.
  std::string without_namespaces = html;
  for (std::size_t at; (at = without_namespaces.find("http://www.w3.org/")) != std::string::npos;)
    without_namespaces.erase(at, 18);
  EXPECT_EQ(without_namespaces.find("http://"), std::string::npos)
      << "the report must not reference the network";
  EXPECT_EQ(html.find("https://"), std::string::npos)
      << "the report must not reference the network";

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
