// The reference weights that ship in weights/ (issue #20): every ladder listed in
// weights/manifest.json loads, matches its sha256 and stays within the git budget, and on a
// small held-out sequence (a scene preset and seed that no training used) each ladder, run as
// `calibench sweep` runs it by default, at least halves the median error in rotation and in
// translation. A quick check, not the
// figures of record: those are in each method's README (validate/specs/reference-heldout.yaml).
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "calibench/learning/learning.hpp"
#include "calibench/learning/reference.hpp"
#include "calibench/methods/builtin.hpp"
#include "cli_run.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using calibench::test::calibench_cli;
using calibench::test::kExe;

namespace {

const std::vector<std::string> kLearned = {"calibnet", "lccnet", "regnet"};

/// The methods weights/manifest.json lists: LCCNet's and RegNet's ladders ship; CalibNet's joins
/// when it is trained (its README, "Reference weights").
std::vector<std::string> shipped() {
  std::vector<std::string> m = learning::reference_methods(learning::reference_weights_dir());
  std::sort(m.begin(), m.end());
  return m;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

TEST(ShippedWeights, EveryLadderLoadsMatchesItsSha256AndFitsTheBudget) {
  methods::register_builtin_methods();  // the architectures load_network builds
  const fs::path dir = learning::reference_weights_dir();
  ASSERT_TRUE(fs::exists(dir / "manifest.json")) << dir;
  const std::vector<std::string> methods = shipped();
  EXPECT_NE(std::find(methods.begin(), methods.end(), "lccnet"), methods.end());
  EXPECT_NE(std::find(methods.begin(), methods.end(), "regnet"), methods.end());
  for (const std::string& m : methods) {
    EXPECT_NE(std::find(kLearned.begin(), kLearned.end(), m), kLearned.end()) << m;
  }
  std::uintmax_t bytes = 0;
  for (const std::string& m : methods) {
    SCOPED_TRACE(m);
    // reference_ladder() recomputes the sha256 and size of every file and throws on a mismatch.
    const learning::ReferenceLadder ref = learning::reference_ladder(m, dir);
    EXPECT_EQ(ref.precision, "fp16");
    EXPECT_EQ(ref.preset, "lean");
    for (const auto& [file, hash] : ref.sha256) {
      EXPECT_EQ(learning::sha256_file(dir / file), hash) << file;
      bytes += fs::file_size(dir / file);
    }
    const learning::LadderManifest ladder = learning::LadderManifest::read(ref.ladder);
    ASSERT_GE(ladder.stages.size(), 2u);
    for (const auto& stage : ladder.stages) {
      const auto net = learning::load_network(ref.ladder.parent_path() / stage.checkpoint,
                                              torch::Device(torch::kCPU), m, "lean");
      EXPECT_EQ(net.meta.storage_precision, "fp16");
      EXPECT_GT(net.meta.epochs_done, 0);
      for (const auto& p : net.net->parameters()) {
        EXPECT_EQ(p.scalar_type(), torch::kFloat);
        EXPECT_TRUE(torch::isfinite(p).all().item<bool>());
      }
    }
    // How it was made and what it measured travel with it.
    const nlohmann::json info = nlohmann::json::parse(ref.info_json);
    for (const char* key : {"commands", "seeds", "heldout"}) {
      EXPECT_TRUE(info.contains(key)) << key << " missing in the manifest's info for " << m;
    }
  }
  EXPECT_LE(bytes, 48u * 1000u * 1000u) << "the weights budget in git is 48 MB";
}

TEST(ShippedWeights, EachLadderHalvesTheMedianErrorOnAHeldOutSequence) {
  ASSERT_TRUE(fs::exists(kExe)) << kExe;
  const fs::path dir =
      fs::temp_directory_path() / ("calibench_shipped_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string out;
  // canyon was never a training scene; seed 5003 no sequence used.
  ASSERT_EQ(calibench_cli("generate --preset kitti --scene canyon --seed 5003 --frames 3 "
                          "--vary-scene frame --quiet --out " +
                              (dir / "heldout").string(),
                          dir, out),
            0)
      << out;
  {
    std::ofstream spec(dir / "spec.yaml");
    spec << "seed: 11\ntrials_per_frame: 3\nprotocols: [uniform]\nranges: [20deg/1.5m]\n"
            "datasets:\n  - {label: heldout, domain: sim, path: heldout}\nmethods:\n";
    for (const std::string& m : shipped()) {
      spec << "  - {name: " << m << ", settings: {device: cpu, threads: 2}}\n";
    }
  }
  ASSERT_EQ(calibench_cli("sweep " + (dir / "spec.yaml").string() + " --quiet --out " +
                              (dir / "sweep").string(),
                          dir, out),
            0)
      << out;
  std::map<std::string, std::vector<double>> rot, trans, rot0, trans0;
  std::ifstream records(dir / "sweep" / "records.jsonl");
  for (std::string line; std::getline(records, line);) {
    if (line.empty()) continue;
    const nlohmann::json r = nlohmann::json::parse(line);
    const std::string m = r.at("method");
    ASSERT_TRUE(r.at("ok").get<bool>()) << line.substr(0, 400);
    EXPECT_EQ(r.at("provenance").value("weights_source", std::string()), "reference") << m;
    rot[m].push_back(r.at("rot_err_deg"));
    trans[m].push_back(r.at("trans_err_cm"));
    rot0[m].push_back(r.at("init_rot_err_deg"));
    trans0[m].push_back(r.at("init_trans_err_cm"));
  }
  ASSERT_FALSE(shipped().empty());
  for (const std::string& m : shipped()) {
    SCOPED_TRACE(m);
    ASSERT_EQ(rot[m].size(), 9u);
    const double rr = median(rot[m]) / median(rot0[m]);
    const double tr = median(trans[m]) / median(trans0[m]);
    std::printf("%s: median %.2f -> %.2f deg (%.2fx), %.1f -> %.1f cm (%.2fx)\n", m.c_str(),
                median(rot0[m]), median(rot[m]), rr, median(trans0[m]), median(trans[m]), tr);
    EXPECT_LT(rr, 0.5);
    EXPECT_LT(tr, 0.5);
  }
  fs::remove_all(dir);
}
