#pragma once
// Published weights into calibench checkpoints (`calibench import-weights`): each authors'
// file (for LCCNet: kitti_iter1.tar ... kitti_iter5.tar, in either torch.save format) becomes
// a checkpoint FILE with its FILE.json sidecar, of a network built with the architecture's
// official_options (for LCCNet, the public code's input pipeline and output convention), and
// the stages are listed in a ladder manifest, so that a sweep or `calibench calibrate` runs
// the published models like any trained here.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "calibench/core/decalibration.hpp"
#include "calibench/learning/pretrained.hpp"
#include "calibench/learning/torch_file.hpp"

namespace calibench::learning {

namespace fs = std::filesystem;

struct ImportJob {
  std::string architecture;      ///< "lccnet"
  std::string preset = "paper";  ///< the published network's size
  std::vector<fs::path> files;   ///< one per stage, in the order inference runs them
  /// The range each file was trained for; empty: the first files.size() ranges of
  /// default_ladder_ranges() (LCCNet's iter1..iter5 are 20/1.5, 10/1.0, 5/0.5, 2/0.2, 1/0.1).
  std::vector<DecalibRange> ranges;
  fs::path out_dir;
  bool force = false;  ///< write into an existing, non-empty folder
};

struct ImportedStage {
  fs::path source;
  fs::path checkpoint;
  TorchFileFormat format = TorchFileFormat::kZip;
  std::optional<std::int64_t> epoch;  ///< the file's "epoch" entry, when it has one
  PretrainedReport report;            ///< loaded, ignored (unused modules) keys
};

struct ImportResult {
  fs::path manifest;  ///< out_dir / ladder.json
  std::vector<ImportedStage> stages;
};

/// Throws ConfigError for an architecture without an official loader, a count of ranges that
/// does not match the files, or an existing non-empty out_dir without `force`; DataError
/// (naming the file) for a file that is not a PyTorch file or does not fit the network
/// (strict: every parameter of ours must be in the file, and no unknown key may be).
ImportResult import_official_weights(const ImportJob& job);

}  // namespace calibench::learning
