// `calibench demo --quick` end to end through the built binary: it must finish, say what it
// does, and leave a report with every section, so the README's main command never breaks.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

TEST(Demo, QuickRunsEndToEndAndWritesTheReport) {
  const fs::path exe = fs::path(CALIBENCH_BINARY_DIR) / "bin" / "calibench";
  ASSERT_TRUE(fs::exists(exe)) << exe;
  const fs::path out =
      fs::temp_directory_path() / ("calibench-test-demo-" + std::to_string(::getpid()));
  fs::remove_all(out);
  const fs::path log = out.string() + ".log";
  const std::string cmd =
      "cd " + fs::temp_directory_path().string() +
      " && CALIBENCH_SHARED=" + fs::path(CALIBENCH_SHARED_DATA).parent_path().string() + " " +
      exe.string() + " demo --quick --quiet --out " + out.string() + " > " + log.string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string text = slurp(log);
  ASSERT_EQ(rc, 0) << text;
  // Says up front what it will do and how long it takes, then reports each step.
  EXPECT_NE(text.find("under 3 minutes"), std::string::npos) << text;
  for (const char* step : {"[1/4]", "[2/4]", "[3/4]", "[4/4]", "demo finished"})
    EXPECT_NE(text.find(step), std::string::npos) << step << "\n" << text;
  const fs::path html = out / "report" / "index.html";
  ASSERT_TRUE(fs::exists(html)) << text;
  EXPECT_NE(text.find(fs::absolute(html).lexically_normal().string()), std::string::npos)
      << "prints the path";
  const std::string page = slurp(html);
  for (const char* s : {"answer", "pictures", "grid", "details"})
    EXPECT_NE(page.find(std::string("<section class=\"report\" id=\"") + s + "\""),
              std::string::npos)
        << s;
  for (const char* s :
       {"paper", "distributions", "axes", "gap", "robustness", "runtime", "provenance"})
    EXPECT_NE(page.find(std::string("<details class=\"more\" id=\"") + s + "\">"),
              std::string::npos)
        << s;
  // A person's first screen (headless Chromium at 1,400 x 900): no horizontal scroll, the
  // headline table in the first 900 px with one row per method, every figure an image that
  // loaded.
  if (fs::exists("/usr/bin/chromium")) {
    const std::string dom = out.string() + ".dom.html";
    const std::string browse =
        "timeout 120 /usr/bin/chromium --headless --no-sandbox --disable-gpu --no-first-run "
        "--disable-background-networking --disable-component-update --disable-sync "
        "--window-size=1400,900 --user-data-dir=" + out.string() + ".profile" +
        " --virtual-time-budget=10000 --dump-dom file://" + fs::absolute(html).string() + " > " +
        dom + " 2>/dev/null";
    ASSERT_EQ(std::system(browse.c_str()), 0);
    std::smatch m;
    const std::string dom_text = slurp(dom);
    ASSERT_TRUE(std::regex_search(dom_text, m, std::regex("data-check=\"([^\"]*)\"")));
    const nlohmann::json check = nlohmann::json::parse(
        std::regex_replace(std::string(m[1]), std::regex("&quot;"), "\""));
    EXPECT_LE(check["scroll_width"].get<int>(), check["client_width"].get<int>()) << check.dump();
    EXPECT_GT(check["headline_bottom"].get<double>(), 0.0);
    EXPECT_LE(check["headline_bottom"].get<double>(), 900.0) << check.dump();
    std::size_t methods = 0;
    {
      std::ifstream in(out / "report" / "tables" / "headline.csv");
      for (std::string line; std::getline(in, line);) ++methods;
    }
    ASSERT_GE(methods, 2u);
    EXPECT_EQ(check["headline_rows"].get<std::size_t>(), methods - 1) << "one row per method";
    EXPECT_GT(check["images"].get<int>(), 0);
    EXPECT_EQ(check["loaded"], check["images"]) << check["failed_src"].dump();
    fs::remove(dom);
    fs::remove_all(out.string() + ".profile");
  }
  EXPECT_TRUE(fs::exists(out / "report" / "figures" / "box_rot.png"));
  EXPECT_TRUE(fs::exists(out / "report" / "tables" / "paper.csv"));
  // Real frames were swept (the shared KITTI samples are found through CALIBENCH_SHARED).
  if (fs::exists(fs::path(CALIBENCH_SHARED_DATA) / "kitti-object")) {
    EXPECT_NE(slurp(out / "report" / "tables" / "paper.csv").find("identity"), std::string::npos);
    EXPECT_NE(page.find("real KITTI"), std::string::npos);
  }
  // A second run reuses the data, weights and sweep of the first.
  ASSERT_EQ(std::system(cmd.c_str()), 0) << slurp(log);
  EXPECT_NE(slurp(log).find("(0 run now"), std::string::npos) << slurp(log);
  fs::remove_all(out);
  fs::remove(log);
}
