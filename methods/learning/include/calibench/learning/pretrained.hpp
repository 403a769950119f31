#pragma once
// Loading weights from PyTorch files written by torch.save (zip archive or the legacy format,
// read by learning/torch_file.hpp): an ImageNet ResNet-18 state dict in torchvision's key layout, or a
// published checkpoint ({"state_dict": {...}, ...}), with key names mapped onto our modules.
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

namespace calibench::learning {

namespace fs = std::filesystem;

/// Ordered (key, tensor) pairs as in the file.
using StateDict = std::vector<std::pair<std::string, torch::Tensor>>;

/// Read a state dict (read_torch_file). When the file's top level is a dict holding
/// "state_dict", "model" or "model_state_dict", that entry is used. Throws DataError naming
/// the file when it is not a dict of tensors.
StateDict read_state_dict(const fs::path& file);
/// Write a state dict as torch.save would (torch::pickle_save), for tests and exports.
/// With `wrap_key` (e.g. "state_dict") it is nested as {wrap_key: {...}, "epoch": 0}.
void write_state_dict(const fs::path& file, const StateDict& state,
                      const std::string& wrap_key = {});

/// Maps a file key to our parameter/buffer name, or nullopt to ignore the key.
using KeyMap = std::function<std::optional<std::string>(const std::string& key)>;

struct PretrainedReport {
  std::vector<std::string> loaded;      ///< our names that received a tensor
  std::vector<std::string> ignored;     ///< file keys the map dropped
  std::vector<std::string> unexpected;  ///< mapped names that the module does not have
  std::vector<std::string> missing;     ///< our names under `required_prefix` left untouched
};

/// Copy tensors into `module`'s parameters and buffers. A shape mismatch throws DataError
/// naming the file key, our name and both shapes. With `strict`, unexpected or missing
/// entries throw too. `required_prefix` limits which of our names count as missing.
PretrainedReport apply_state_dict(torch::nn::Module& module, const StateDict& state,
                                  const KeyMap& map, bool strict,
                                  const std::string& required_prefix = {},
                                  const std::string& file = {});

/// Key map for a torchvision ResNet-18 state dict onto a ResNetEncoder registered under
/// `prefix` ("rgb."): conv1/bn1/layerN.M.* keep their names, fc.* is ignored.
KeyMap torchvision_resnet_map(const std::string& prefix);

/// Our parameters and buffers as a StateDict (names as in named_parameters/named_buffers).
StateDict module_state(torch::nn::Module& module);

}  // namespace calibench::learning
