#pragma once
// Reading the files Python's torch.save writes, in both of its container formats, without
// Python: the zip archive of torch >= 1.6 (archive/data.pkl plus one record per storage) and
// the legacy stream of torch <= 1.5 (magic number, protocol and sys_info pickles, the object
// pickle, the storage keys, then the raw storages), in which the published LCCNet, CMRNet and
// RegNet-era checkpoints were saved and which torch::pickle_load cannot read.
//
// The pickles are run by a small unpickler of our own (protocols 0-5 as torch.save uses them)
// that knows the few globals a checkpoint names: collections.OrderedDict, the torch storage
// types and torch._utils._rebuild_tensor(_v2) / _rebuild_parameter. Any other global becomes
// an opaque object, which is fine anywhere except as a state-dict value.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

namespace calibench::learning {

namespace fs = std::filesystem;

enum class TorchFileFormat {
  kZip,     ///< torch >= 1.6 (and torch::pickle_save)
  kLegacy,  ///< torch 0.4 - 1.5, and later ones with _use_new_zipfile_serialization=False
};

struct TorchFile {
  TorchFileFormat format = TorchFileFormat::kZip;
  /// The state dict: the top-level dict itself, or its "state_dict", "model" or
  /// "model_state_dict" entry when that is a dict. Tensors are contiguous CPU copies.
  std::vector<std::pair<std::string, torch::Tensor>> state;
  std::string state_key;                    ///< the entry used ("" for the top level)
  std::vector<std::string> top_level_keys;  ///< string keys of the top-level dict
  std::optional<std::int64_t> epoch;        ///< the top-level "epoch" entry, when an integer
};

/// Throws DataError naming the file and what was expected: not a PyTorch file, a tar-format
/// file of torch < 0.4, a big-endian file, a truncated storage, or a state-dict entry that is
/// not a tensor.
TorchFile read_torch_file(const fs::path& file);

/// Bytes in memory (`name` is used in errors).
TorchFile read_torch_bytes(const std::string& bytes, const std::string& name);

}  // namespace calibench::learning
