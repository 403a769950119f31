#pragma once
// Checkpoints: the network's parameters and buffers in LibTorch serialisation (FILE), a JSON
// metadata sidecar (FILE.json), and for resuming the optimizer state (FILE.optim). Every file
// is written atomically. Loading refuses a file whose metadata does not match the network.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/defaults.hpp"
#include "calibench/learning/net.hpp"

namespace calibench::learning {

namespace fs = std::filesystem;

/// Validation errors with the validator's definitions: rotation = geodesic angle of
/// R_est R_gt^T, translation = |t_est - t_gt|.
struct ErrorSummary {
  std::size_t n = 0;
  double rot_deg_mean = 0.0, rot_deg_median = 0.0;
  double trans_cm_mean = 0.0, trans_cm_median = 0.0;
};

struct CheckpointMeta {
  int format = 1;
  std::string architecture;
  std::string preset;
  int input_width = 0, input_height = 0;
  DecalibRange range;
  DecalibProtocol protocol = kDefaultProtocol;
  std::vector<std::string> training_data;
  std::vector<std::string> validation_data;
  std::uint64_t seed = 0;
  int epochs_planned = 0;
  int epochs_done = 0;
  std::string calibench_version;
  std::string torch_version;
  std::string created_utc;
  std::string settings_json;  ///< the TrainSettings in effect, as JSON text
  /// The architecture's own settings (loss weights, ...), resolved (every key), as JSON
  /// object text; "{}" for none. The network is rebuilt with them on loading.
  std::string architecture_options = "{}";
  /// How FILE stores the floating-point weights: "fp32" (training checkpoints) or "fp16"
  /// (export_checkpoint: half the size, loaded back into fp32 networks).
  std::string storage_precision = "fp32";
  ErrorSummary initial;       ///< validation errors of T_init itself
  ErrorSummary final_errors;  ///< validation errors after the last finished epoch

  std::string to_json() const;
  /// Throws DataError naming `file` and the field when the JSON is malformed.
  static CheckpointMeta from_json(const std::string& text, const std::string& file);
};

/// Now, as CheckpointMeta::created_utc writes it ("2026-12-17T08:00:00Z").
std::string utc_timestamp();

fs::path metadata_path(const fs::path& checkpoint);   ///< FILE.json
fs::path optimizer_path(const fs::path& checkpoint);  ///< FILE.optim

/// Write FILE, FILE.json and (when given) FILE.optim atomically. The sidecar goes last, so a
/// checkpoint whose sidecar reports N epochs has weights of at least N epochs. FILE.optim
/// written here holds the optimizer state alone; training writes save_training_state().
void save_checkpoint(const fs::path& file, CalibrationNet& net, const CheckpointMeta& meta,
                     torch::optim::Optimizer* optimizer = nullptr);

/// Training's per-epoch save. FILE.optim is the resume state, written first in one atomic
/// write: the weights, the optimizer state and the sidecar together. FILE and FILE.json follow
/// for users. Three files cannot be replaced at once, so a kill between them leaves FILE and
/// FILE.json one epoch behind FILE.optim, never a mix that resumes wrongly.
void save_training_state(const fs::path& file, CalibrationNet& net, const CheckpointMeta& meta,
                         torch::optim::Optimizer& optimizer);

/// The sidecar of the state a resume would continue from: FILE.optim's when it holds one
/// (save_training_state), else FILE.json's; nullopt when neither exists.
std::optional<CheckpointMeta> read_resume_meta(const fs::path& file);

/// Restore the state that save_training_state() wrote (or, for checkpoints written before
/// it, FILE + FILE.optim + FILE.json) into `net` and `optimizer`, then rewrite FILE and
/// FILE.json from it, so that they agree with FILE.optim again. Returns the sidecar.
CheckpointMeta load_training_state(const fs::path& file, CalibrationNet& net, int input_width,
                                   int input_height, torch::optim::Optimizer& optimizer);

/// Write `net`'s weights as `precision` ("fp32" or "fp16") into FILE and FILE.json (atomic),
/// with `meta` (its storage_precision set to `precision`). The network is unchanged. Throws
/// ConfigError for another precision.
void export_checkpoint(const fs::path& file, CalibrationNet& net, CheckpointMeta meta,
                       const std::string& precision);

/// Read only the sidecar. Throws DataError when missing or malformed.
CheckpointMeta read_checkpoint_meta(const fs::path& file);

/// Throws DataError naming the file and every mismatching field (architecture, preset, input
/// size) when `meta` does not describe `net` at `input_width` x `input_height`.
void check_compatible(const CheckpointMeta& meta, const CalibrationNet& net, int input_width,
                      int input_height, const fs::path& file);

/// Load weights (and the optimizer state when given and present) into an existing network,
/// after check_compatible(). fp16 files are read into the network's fp32 tensors. Returns the
/// metadata.
CheckpointMeta load_checkpoint(const fs::path& file, CalibrationNet& net, int input_width,
                               int input_height, torch::optim::Optimizer* optimizer = nullptr);

/// A network built through the ArchitectureRegistry from the sidecar, with its weights, on
/// `device`, in eval mode. `expected_architecture`/`expected_preset` (when not empty) must
/// match the sidecar or a DataError is thrown.
struct LoadedNetwork {
  std::shared_ptr<CalibrationNet> net;
  CheckpointMeta meta;
};
LoadedNetwork load_network(const fs::path& file, const torch::Device& device,
                           const std::string& expected_architecture = {},
                           const std::string& expected_preset = {});

}  // namespace calibench::learning
