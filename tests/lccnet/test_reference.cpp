// Reference weights (learning/reference.hpp): fp16 export loaded back into fp32, the weights
// manifest and its sha256 checks, the default `weights: reference` of a learned method with its
// provenance, and the stage `train --init reference` starts from.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "../learning/synthetic_scene.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/lccnet/lccnet.hpp"
#include "calibench/learning/learning.hpp"
#include "lccnet_test_support.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::learning;
using calibench::test_support::register_lccnet_once;
using calibench::test_support::temp_dir;

namespace {

/// A tiny LCCNet checkpoint for `range` with random weights (seed) and off-default buffers.
fs::path tiny_checkpoint(const fs::path& file, const DecalibRange& range, int seed) {
  torch::manual_seed(seed);
  auto net = ArchitectureRegistry::instance().get("lccnet").create("tiny");
  {
    torch::NoGradGuard no_grad;
    for (auto& b : net->buffers())
      if (b.is_floating_point()) b.uniform_(0.5, 1.5);
  }
  CheckpointMeta meta;
  meta.architecture = "lccnet";
  meta.preset = "tiny";
  meta.input_width = 128;
  meta.input_height = 64;
  meta.range = range;
  meta.seed = static_cast<std::uint64_t>(seed);
  save_checkpoint(file, *net, meta);
  return file;
}

/// Environment variable set for one scope.
struct ScopedEnv {
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (old_.empty()) {
      ::unsetenv(name_);
    } else {
      ::setenv(name_, old_.c_str(), 1);
    }
  }
  const char* name_;
  std::string old_;
};

}  // namespace

TEST(Reference, Sha256OfKnownBytes) {
  const fs::path dir = temp_dir("reference", "sha");
  write_file_atomic(dir / "abc", "abc");
  EXPECT_EQ(sha256_file(dir / "abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");  // FIPS 180-2
  write_file_atomic(dir / "empty", "");
  EXPECT_EQ(sha256_file(dir / "empty"),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_THROW(sha256_file(dir / "missing"), DataError);
  fs::remove_all(dir);
}

TEST(Reference, Fp16ExportLoadsIntoFp32AtHalfTheSize) {
  register_lccnet_once();
  const fs::path dir = temp_dir("reference", "fp16");
  const fs::path fp32 = tiny_checkpoint(dir / "w.pt", DecalibRange::from_deg_m(20, 1.5), 3);
  const LoadedNetwork original = load_network(fp32, torch::kCPU, "lccnet", "tiny");
  export_checkpoint(dir / "half.pt", *original.net, original.meta, "fp16");
  // The exporting network is unchanged (still fp32, same values).
  const LoadedNetwork again = load_network(fp32, torch::kCPU, "lccnet", "tiny");
  for (const auto& p : original.net->named_parameters()) {
    EXPECT_EQ(p.value().scalar_type(), torch::kFloat) << p.key();
    EXPECT_TRUE(torch::equal(p.value(), again.net->named_parameters()[p.key()])) << p.key();
  }
  EXPECT_EQ(read_checkpoint_meta(dir / "half.pt").storage_precision, "fp16");
  EXPECT_EQ(read_checkpoint_meta(fp32).storage_precision, "fp32");
  const LoadedNetwork half = load_network(dir / "half.pt", torch::kCPU, "lccnet", "tiny");
  // Every float tensor is the fp32 original rounded to fp16, held in fp32; integer buffers
  // (batch-norm counters) are exact.
  const auto params = original.net->named_parameters();
  for (const auto& p : half.net->named_parameters()) {
    ASSERT_EQ(p.value().scalar_type(), torch::kFloat) << p.key();
    const auto expected = params[p.key()].to(torch::kHalf).to(torch::kFloat);
    EXPECT_TRUE(torch::equal(p.value(), expected)) << p.key();
  }
  const auto buffers = original.net->named_buffers();
  for (const auto& b : half.net->named_buffers()) {
    const auto& o = buffers[b.key()];
    EXPECT_EQ(b.value().scalar_type(), o.scalar_type()) << b.key();
    if (o.is_floating_point()) {
      EXPECT_TRUE(torch::equal(b.value(), o.to(torch::kHalf).to(o.scalar_type()))) << b.key();
    } else {
      EXPECT_TRUE(torch::equal(b.value(), o)) << b.key();
    }
  }
  const double ratio = static_cast<double>(fs::file_size(dir / "half.pt")) /
                       static_cast<double>(fs::file_size(fp32));
  EXPECT_GT(ratio, 0.40);
  EXPECT_LT(ratio, 0.60);
  // Predictions agree to fp16 precision.
  torch::manual_seed(8);
  const auto rgb = torch::randn({1, 3, 64, 128});
  const auto lidar = torch::rand({1, 1, 64, 128});
  torch::NoGradGuard no_grad;
  const auto a = original.net->forward(rgb, lidar);
  const auto b = half.net->forward(rgb, lidar);
  EXPECT_LT((a.translation - b.translation).abs().max().item<double>(), 1e-2);
  EXPECT_LT((a.rotation - b.rotation).abs().max().item<double>(), 1e-2);
  EXPECT_THROW(export_checkpoint(dir / "x.pt", *original.net, original.meta, "int8"), ConfigError);
  fs::remove_all(dir);
}

TEST(Reference, ManifestChecksEveryFileAndTheMethodUsesItByDefault) {
  register_lccnet_once();
  const fs::path dir = temp_dir("reference", "manifest");
  const fs::path s1 =
      tiny_checkpoint(dir / "train" / "s1.pt", DecalibRange::from_deg_m(20, 1.5), 4);
  const fs::path s2 =
      tiny_checkpoint(dir / "train" / "s2.pt", DecalibRange::from_deg_m(10, 1.0), 5);
  assemble_ladder({s1, s2}, dir / "train" / "ladder.json");
  const fs::path weights = dir / "weights";
  const fs::path ladder = export_ladder(dir / "train" / "ladder.json", "fp16", weights / "lccnet");
  register_reference_ladder(weights, "lccnet", R"({"command": "test", "seed": 4})");

  const ReferenceLadder r = reference_ladder("lccnet", weights);
  EXPECT_EQ(r.preset, "tiny");
  EXPECT_EQ(r.precision, "fp16");
  EXPECT_EQ(r.ladder, fs::absolute(ladder).lexically_normal());
  EXPECT_EQ(r.sha256.size(), 5u);  // ladder.json and two stages with their sidecars
  EXPECT_EQ(r.sha256.at("lccnet/ladder.json"), sha256_file(ladder));
  EXPECT_EQ(reference_methods(weights), std::vector<std::string>{"lccnet"});
  // No reference for another method: a ConfigError that says what to do.
  try {
    reference_ladder("regnet", weights);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("weights: PATH"), std::string::npos) << e.what();
  }
  // The stage to fine-tune from: the one of the same range, else the first.
  std::string chosen;
  EXPECT_EQ(reference_stage_for(r, DecalibRange::from_deg_m(10, 1.0), &chosen).filename(),
            "stage2_10deg_1m.pt");
  EXPECT_NE(chosen.find("stage2"), std::string::npos);
  EXPECT_EQ(reference_stage_for(r, DecalibRange::from_deg_m(5, 0.5), &chosen).filename(),
            "stage1_20deg_1.5m.pt");
  EXPECT_NE(chosen.find("no stage was trained for"), std::string::npos);

  {
    // `weights` left out: the method runs the reference ladder and names it in its provenance.
    ScopedEnv env("CALIBENCH_WEIGHTS", weights.string());
    YAML::Node config;
    config["device"] = "cpu";
    auto method = methods::MethodRegistry::instance().create("lccnet", config);
    EXPECT_EQ(method->settings()["weights"].as<std::string>(), "reference");
    const Frame frame = synthetic::make_frame(3, 0);
    const methods::Estimate e = methods::run_method(*method, frame, frame.T_cam_lidar, {});
    ASSERT_TRUE(e.ok) << e.failure_reason;
    EXPECT_EQ(e.stages.size(), 2u);
    EXPECT_EQ(e.provenance.at("weights"), r.ladder.string());
    EXPECT_EQ(e.provenance.at("weights_sha256"), sha256_file(ladder));
    EXPECT_EQ(e.provenance.at("weights_source"), "reference");
    // The same ladder given by path predicts the same.
    config["weights"] = ladder.string();
    auto by_path = methods::MethodRegistry::instance().create("lccnet", config);
    const methods::Estimate p = methods::run_method(*by_path, frame, frame.T_cam_lidar, {});
    EXPECT_TRUE(p.T_est.matrix().isApprox(e.T_est.matrix(), 1e-12));
    EXPECT_EQ(p.provenance.at("weights_source"), "user");

    // A changed byte in a stage file is refused with the file and both hashes.
    const fs::path stage = weights / "lccnet" / "stage2_10deg_1m.pt";
    std::string bytes = read_file(stage);
    bytes[bytes.size() / 2] ^= 0x01;
    write_file_atomic(stage, bytes);
    config.remove("weights");
    try {
      methods::MethodRegistry::instance().create("lccnet", config);
      FAIL() << "expected DataError";
    } catch (const DataError& ex) {
      const std::string what = ex.what();
      EXPECT_NE(what.find("stage2_10deg_1m.pt"), std::string::npos) << what;
      EXPECT_NE(what.find("sha256"), std::string::npos) << what;
    }
    // A truncated file (a Git LFS pointer, say) is refused by its size.
    write_file_atomic(stage, "version https://git-lfs.github.com/spec/v1\n");
    EXPECT_THROW(reference_ladder("lccnet", weights), DataError);
  }
  // A folder without a manifest has no reference weights.
  EXPECT_THROW(reference_ladder("lccnet", dir / "train"), DataError);
  fs::remove_all(dir);
}
