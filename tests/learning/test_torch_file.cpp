// The torch.save reader (learning/torch_file.hpp) on files CPython's pickle module wrote as
// torch.save drives it (tests/data/torch/make_fixtures.py): the legacy format of torch <= 1.5,
// in which the published LCCNet checkpoints were saved, and the zip format of torch >= 1.6.
// Every value is recomputed from the generator's formula, so a misread byte fails.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/learning/pretrained.hpp"
#include "calibench/learning/torch_file.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::learning;

namespace {

const fs::path kFixtures = fs::path(CALIBENCH_SOURCE_DIR) / "tests" / "data" / "torch";

/// make_fixtures.py's value of element i (row-major, logical order) of the k-th tensor.
double fixture_value(std::int64_t i, std::int64_t k, const std::string& key) {
  const std::int64_t r = (7 * i + 13 * k) % 101;
  if (key.size() >= 12 && key.compare(key.size() - 12, 12, ".running_var") == 0) {
    return (r + 1) / 64.0;
  }
  return (r - 50) / 64.0;
}

void expect_fixture_values(const TorchFile& f) {
  ASSERT_GT(f.state.size(), 100u);
  for (std::size_t k = 0; k < f.state.size(); ++k) {
    const auto& [key, t] = f.state[k];
    SCOPED_TRACE(key);
    if (key.find("num_batches_tracked") != std::string::npos) {
      EXPECT_EQ(t.scalar_type(), torch::kLong);
      EXPECT_EQ(t.dim(), 0);
      EXPECT_EQ(t.item<std::int64_t>(), 7);
      continue;
    }
    ASSERT_EQ(t.scalar_type(), torch::kFloat);
    const auto flat = t.contiguous().view({-1});
    const float* p = flat.data_ptr<float>();
    for (std::int64_t i = 0; i < flat.numel(); ++i) {
      ASSERT_EQ(p[i], static_cast<float>(fixture_value(i, static_cast<std::int64_t>(k), key)))
          << "element " << i;
    }
  }
}

const torch::Tensor& entry(const TorchFile& f, const std::string& key) {
  for (const auto& [k, t] : f.state) {
    if (k == key) return t;
  }
  throw std::runtime_error("no key " + key);
}

}  // namespace

TEST(TorchFile, ReadsTheLegacyFormatOfTorch10) {
  const TorchFile f = read_torch_file(kFixtures / "lccnet_official_tiny_legacy.tar");
  EXPECT_EQ(f.format, TorchFileFormat::kLegacy);
  EXPECT_EQ(f.state_key, "state_dict");
  EXPECT_EQ(f.top_level_keys, (std::vector<std::string>{"epoch", "state_dict", "optimizer",
                                                        "train_loss", "test_loss"}));
  ASSERT_TRUE(f.epoch.has_value());
  EXPECT_EQ(*f.epoch, 120);
  // The state dict in file order, starting as models/LCCNet.py registers its modules.
  EXPECT_EQ(f.state.front().first, "net_encoder.encoder.conv1.weight");
  EXPECT_EQ(f.state.back().first, "fc2_rot.bias");
  EXPECT_EQ(entry(f, "net_encoder.encoder.conv1.weight").sizes(), (c10::IntArrayRef{1, 3, 7, 7}));
  EXPECT_EQ(entry(f, "conv1_lidar.bias").sizes(), (c10::IntArrayRef{1}));
  EXPECT_EQ(entry(f, "fc1.weight").sizes(), (c10::IntArrayRef{4, 95 * 2 * 4}));
  // fc2_rot.weight is a transposed view of its storage (strides (1, 4)): read as a [4, 4]
  // tensor whose row-major values follow the formula.
  expect_fixture_values(f);
}

TEST(TorchFile, ReadsTheZipFormatOfTorch16AndLater) {
  const TorchFile zip = read_torch_file(kFixtures / "lccnet_official_tiny_zip.pth");
  EXPECT_EQ(zip.format, TorchFileFormat::kZip);
  EXPECT_EQ(zip.state_key, "state_dict");
  expect_fixture_values(zip);
  const TorchFile legacy = read_torch_file(kFixtures / "lccnet_official_tiny_legacy.tar");
  ASSERT_EQ(zip.state.size(), legacy.state.size());
  for (std::size_t k = 0; k < zip.state.size(); ++k) {
    EXPECT_EQ(zip.state[k].first, legacy.state[k].first);
    EXPECT_TRUE(torch::equal(zip.state[k].second, legacy.state[k].second));
  }
  // read_state_dict (the loaders' entry point) goes through the same reader.
  EXPECT_EQ(read_state_dict(kFixtures / "lccnet_official_tiny_legacy.tar").size(),
            legacy.state.size());
}

TEST(TorchFile, BadFilesAreRefusedWithTheReason) {
  const std::string legacy = read_file(kFixtures / "lccnet_official_tiny_legacy.tar");
  auto message = [](const std::string& bytes) {
    try {
      read_torch_bytes(bytes, "weights.tar");
    } catch (const DataError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  // Cut inside the last storage.
  const std::string cut = message(legacy.substr(0, legacy.size() - 10));
  EXPECT_NE(cut.find("weights.tar"), std::string::npos) << cut;
  EXPECT_NE(cut.find("truncated"), std::string::npos) << cut;
  // Cut inside the object pickle.
  EXPECT_NE(message(legacy.substr(0, 4000)).find("unexpected end of data"), std::string::npos);
  EXPECT_NE(message("hello, not a checkpoint").find("not a PyTorch file"), std::string::npos);
  // A legacy stream whose protocol-version pickle holds a malformed text integer.
  const std::string bad_number = legacy.substr(0, 15) + "Iabc\n.";
  EXPECT_NE(message(bad_number).find("malformed number"), std::string::npos) << message(bad_number);
  std::string tar(1024, '\0');
  tar.replace(257, 5, "ustar");
  EXPECT_NE(message(tar).find("tar-format"), std::string::npos);
  EXPECT_THROW(read_torch_file(kFixtures / "missing.pth"), DataError);
}
