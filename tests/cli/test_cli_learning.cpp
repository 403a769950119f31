// The learned-method commands as a user runs them: `calibench generate --preset fixture`, then
// `train-ladder` (two stages, one epoch each), `calibrate` with the ladder it wrote, and
// `import-weights` of a file in the authors' LCCNet key layout, each through the built binary.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "calibench/lccnet/lccnet.hpp"
#include "calibench/learning/learning.hpp"
#include "cli_run.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using calibench::test::calibench_cli;
using calibench::test::kExe;
using calibench::test::slurp;

namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("calibench_cli_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

}  // namespace

TEST(CliLearning, TrainLadderThenCalibrateWithIt) {
  ASSERT_TRUE(fs::exists(kExe)) << kExe;
  const fs::path dir = temp_dir("ladder");
  std::string out;
  ASSERT_EQ(
      calibench_cli("generate --preset fixture --seed 3 --quiet --out " + (dir / "data").string(),
                    dir, out),
      0)
      << out;
  ASSERT_EQ(calibench_cli("train-ladder --method lccnet --preset tiny --data " +
                              (dir / "data").string() + " --val " + (dir / "data").string() +
                              " --ranges '10,0.5;5,0.2' --epochs 1 --batch 2 --threads 1 "
                              "--workers 1 --seed 4 --quiet --out " +
                              (dir / "w").string(),
                          dir, out),
            0)
      << out;
  const learning::LadderManifest m = learning::LadderManifest::read(dir / "w" / "ladder.json");
  ASSERT_EQ(m.stages.size(), 2u);
  EXPECT_EQ(m.stages[1].range.label(), DecalibRange::from_deg_m(5, 0.2).label());
  for (const auto& s : m.stages) {
    const learning::CheckpointMeta meta = learning::read_checkpoint_meta(dir / "w" / s.checkpoint);
    EXPECT_EQ(meta.epochs_done, 1);
    EXPECT_EQ(meta.preset, "tiny");
    EXPECT_EQ(meta.validation_data.size(), 1u);
  }
  ASSERT_EQ(calibench_cli("calibrate --method lccnet --weights " +
                              (dir / "w" / "ladder.json").string() + " --data " +
                              (dir / "data").string() + " --frame 0 --decalib 5,0.2 --seed 1",
                          dir, out),
            0)
      << out;
  EXPECT_NE(out.find("stage2"), std::string::npos) << out;

  // The same two checkpoints assembled by make-ladder into a manifest elsewhere.
  ASSERT_EQ(calibench_cli("make-ladder " + (dir / "w" / m.stages[0].checkpoint).string() + " " +
                              (dir / "w" / m.stages[1].checkpoint).string() + " --out " +
                              (dir / "w2" / "ladder.json").string(),
                          dir, out),
            0)
      << out;
  const learning::LadderManifest m2 = learning::LadderManifest::read(dir / "w2" / "ladder.json");
  ASSERT_EQ(m2.stages.size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(m2.stages[k].name, m.stages[k].name);
    EXPECT_EQ(m2.stages[k].checkpoint, fs::path("..") / "w" / m.stages[k].checkpoint);
  }
  EXPECT_EQ(m2.preset, "tiny");

  // The ladder through the validator: `summarize --by-dataset` lists both stages' errors.
  {
    std::ofstream spec(dir / "spec.yaml");
    spec << "seed: 5\ntrials_per_frame: 1\nprotocols: [uniform]\nranges: [5deg/0.2m]\n"
            "datasets:\n  - {label: fixture, domain: sim, path: data}\n"
            "methods:\n  - identity\n"
            "  - {name: lccnet, label: ladder, settings: {weights: w/ladder.json, threads: 1}}\n";
  }
  ASSERT_EQ(calibench_cli("sweep " + (dir / "spec.yaml").string() + " --out " +
                              (dir / "sweep").string() + " --quiet",
                          dir, out),
            0)
      << out;
  ASSERT_EQ(calibench_cli("summarize --by-dataset " + (dir / "sweep").string(), dir, out), 0)
      << out;
  const auto row = out.find("\nfixture            ladder");
  ASSERT_NE(row, std::string::npos) << out;
  const std::string line = out.substr(row + 1, out.find('\n', row + 1) - row - 1);
  EXPECT_NE(line.find("3 (0)"), std::string::npos) << line;
  EXPECT_NE(line.find("stage1-10deg/0.5m "), std::string::npos) << line;
  EXPECT_NE(line.find(", stage2-5deg/0.2m "), std::string::npos) << line;
  fs::remove_all(dir);
}

TEST(CliLearning, ImportWeightsOfTheOfficialLayout) {
  ASSERT_TRUE(fs::exists(kExe)) << kExe;
  const fs::path dir = temp_dir("import");
  // A file with the authors' keys for the tiny preset: our network's weights renamed back.
  lccnet::LCCNetImpl net(lccnet::LCCNetConfig::preset_config("tiny"));
  learning::StateDict official;
  for (const auto& [name, t] : learning::module_state(net)) {
    std::string key = name;
    auto swap = [&](const std::string& ours, const std::string& theirs) {
      if (key.rfind(ours, 0) == 0) key = theirs + key.substr(ours.size());
    };
    swap("rgb.", "net_encoder.encoder.");
    swap("lidar.conv1.", "conv1_lidar.");
    for (int n = 1; n <= 4; ++n) {
      swap("lidar.layer" + std::to_string(n) + ".", "layer" + std::to_string(n) + "_lidar.");
    }
    for (int k = 0; k <= 4; ++k) {
      swap("aggregation" + std::to_string(k) + ".", "conv6_" + std::to_string(k) + ".0.");
    }
    swap("fc_translation1.", "fc1_trasl.");
    swap("fc_rotation1.", "fc1_rot.");
    swap("fc_translation2.", "fc2_trasl.");
    swap("fc_rotation2.", "fc2_rot.");
    official.emplace_back("module." + key, t);  // saved from nn.DataParallel
  }
  learning::write_state_dict(dir / "kitti_iter1.tar", official, "state_dict");
  std::string out;
  ASSERT_EQ(calibench_cli("import-weights --method lccnet --preset tiny " +
                              (dir / "kitti_iter1.tar").string() + " --out " + (dir / "w").string(),
                          dir, out),
            0)
      << out;
  EXPECT_NE(out.find("ladder manifest"), std::string::npos) << out;
  const learning::LadderManifest m = learning::LadderManifest::read(dir / "w" / "ladder.json");
  ASSERT_EQ(m.stages.size(), 1u);
  EXPECT_EQ(m.stages[0].range.label(), DecalibRange::from_deg_m(20, 1.5).label());
  // The output folder exists now: refused without --force, with a message naming it.
  EXPECT_NE(calibench_cli("import-weights --method lccnet --preset tiny " +
                              (dir / "kitti_iter1.tar").string() + " --out " + (dir / "w").string(),
                          dir, out),
            0);
  EXPECT_NE(out.find("--force"), std::string::npos) << out;
  // The wrong preset: a shape error that names the file and the key.
  EXPECT_NE(
      calibench_cli("import-weights --method lccnet --preset small --force " +
                        (dir / "kitti_iter1.tar").string() + " --out " + (dir / "w2").string(),
                    dir, out),
      0);
  EXPECT_NE(out.find("kitti_iter1.tar"), std::string::npos) << out;
  EXPECT_NE(out.find("does not fit"), std::string::npos) << out;
  fs::remove_all(dir);
}

// Reference weights as a user meets them: a trained ladder exported in fp16 and registered
// (export-weights --register), then found through CALIBENCH_WEIGHTS by `calibrate` with no
// --weights, and fine-tuned on the real KITTI frames with `train --init reference`.
TEST(CliLearning, ReferenceWeightsExportDefaultAndFineTuneOnKitti) {
  ASSERT_TRUE(fs::exists(kExe)) << kExe;
  const fs::path kitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  ASSERT_TRUE(fs::exists(kitti)) << kitti << " (the shared KITTI frames) is missing";
  const fs::path dir = temp_dir("reference");
  std::string out;
  ASSERT_EQ(
      calibench_cli("generate --preset fixture --seed 5 --quiet --out " + (dir / "data").string(),
                    dir, out),
      0)
      << out;
  ASSERT_EQ(calibench_cli("train-ladder --method lccnet --preset tiny --data " +
                              (dir / "data").string() +
                              " --ranges '20,1.5;10,1.0' --epochs 1 --batch 2 --threads 1 "
                              "--workers 1 --seed 4 --quiet --out " +
                              (dir / "w").string(),
                          dir, out),
            0)
      << out;
  {
    std::ofstream info(dir / "info.json");
    info << R"json({"command": "train-ladder ... (test)", "seed": 4})json";
  }
  const fs::path weights = dir / "weights";
  ASSERT_EQ(calibench_cli("export-weights " + (dir / "w" / "ladder.json").string() +
                              " --precision fp16 --out " + (weights / "lccnet").string() +
                              " --register lccnet --info " + (dir / "info.json").string(),
                          dir, out),
            0)
      << out;
  EXPECT_NE(out.find("fp16"), std::string::npos) << out;
  ASSERT_TRUE(fs::exists(weights / "manifest.json"));
  const learning::ReferenceLadder ref = learning::reference_ladder("lccnet", weights);
  EXPECT_EQ(ref.precision, "fp16");
  // --register needs the folder named after the method.
  EXPECT_NE(calibench_cli("export-weights " + (dir / "w" / "ladder.json").string() + " --out " +
                              (dir / "elsewhere").string() + " --register lccnet",
                          dir, out),
            0);
  EXPECT_NE(out.find("--register lccnet needs --out FOLDER/lccnet"), std::string::npos) << out;

  ::setenv("CALIBENCH_WEIGHTS", weights.string().c_str(), 1);
  // calibrate with no --weights runs the reference ladder (both stages).
  EXPECT_EQ(calibench_cli("calibrate --method lccnet --data " + (dir / "data").string() +
                              " --frame 0 --decalib 20,1.5 --seed 1",
                          dir, out),
            0)
      << out;
  EXPECT_NE(out.find("stage2"), std::string::npos) << out;
  // Fine-tuning on the real KITTI frames (their own calibration) from the reference stage of
  // the range, at the reference's preset.
  EXPECT_EQ(calibench_cli("train --method lccnet --init reference --range 10,1.0 --data " +
                              kitti.string() + " --epochs 1 --batch 2 --max-train-samples 2 "
                              "--max-val-samples 2 --val " + kitti.string() +
                              " --threads 1 --workers 1 --seed 3 --quiet --out " +
                              (dir / "ft" / "stage2.pt").string(),
                          dir, out),
            0)
      << out;
  EXPECT_NE(out.find("starting from reference lccnet stage2"), std::string::npos) << out;
  const learning::CheckpointMeta ft = learning::read_checkpoint_meta(dir / "ft" / "stage2.pt");
  EXPECT_EQ(ft.preset, "tiny");
  EXPECT_EQ(ft.epochs_done, 1);
  ASSERT_EQ(ft.training_data.size(), 1u);
  EXPECT_NE(ft.training_data[0].find("kitti-object"), std::string::npos);
  // train-ladder does not take the reference; it says how to fine-tune stage by stage.
  EXPECT_NE(calibench_cli("train-ladder --method lccnet --init reference --data " +
                              kitti.string() + " --out " + (dir / "ft2").string(),
                          dir, out),
            0);
  EXPECT_NE(out.find("train --init reference"), std::string::npos) << out;
  // A damaged reference file stops calibrate with the file named.
  {
    std::ofstream damage(weights / "lccnet" / "stage1_20deg_1.5m.pt", std::ios::app);
    damage << "x";
  }
  EXPECT_NE(calibench_cli("calibrate --method lccnet --data " + (dir / "data").string() +
                              " --frame 0 --decalib 20,1.5 --seed 1",
                          dir, out),
            0);
  EXPECT_NE(out.find("stage1_20deg_1.5m.pt"), std::string::npos) << out;
  ::unsetenv("CALIBENCH_WEIGHTS");
  fs::remove_all(dir);
}
