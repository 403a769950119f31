#pragma once
// Registry of learned architectures by name ("lccnet", "regnet", "calibnet"). The trainer,
// the checkpoint loader, the ladder and the generic learned Method build networks through it,
// so a new architecture plugs in by calling ArchitectureRegistry::instance().add(...) from its
// module's register function.
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "calibench/learning/defaults.hpp"
#include "calibench/learning/net.hpp"
#include "calibench/learning/preprocess.hpp"

namespace calibench::learning {

namespace fs = std::filesystem;

struct PretrainedReport;  // pretrained.hpp

struct Architecture {
  std::string name;         ///< "lccnet"
  std::string description;  ///< one line, for `calibench methods`
  std::vector<std::string> presets{kPresetNames.begin(), kPresetNames.end()};
  /// Build an untrained network for a preset with default settings. Throws ConfigError for an
  /// unknown preset.
  std::function<std::shared_ptr<CalibrationNet>(const std::string& preset)> create;
  /// Optional: the architecture's own settings (loss weights, ...). Reads a YAML map strictly
  /// (learning/options.hpp: unknown keys and bad values throw ConfigError) and returns every
  /// setting with its value, defaults filled in, as a JSON object text. Without it the
  /// architecture takes no settings.
  std::function<std::string(const YAML::Node& options)> resolve_options;
  /// With resolve_options: build an untrained network with those settings.
  std::function<std::shared_ptr<CalibrationNet>(const std::string& preset,
                                                const YAML::Node& options)>
      create_with_options;
  /// The input pipeline the preset expects (input size, depth encoding, ...).
  std::function<PreprocessSettings(const std::string& preset)> preprocess;
  /// Optional: the input pipeline when it depends on the architecture's settings too (for
  /// example LCCNet's official_io). Use preprocess_settings(), which falls back to preprocess.
  std::function<PreprocessSettings(const std::string& preset, const YAML::Node& options)>
      preprocess_with_options;
  /// The loss needs LossTarget::lidar_gt (a depth image projected with T_gt; CalibNet).
  bool needs_gt_depth = false;
  /// Optional: load the RGB branch from an ImageNet ResNet-18 file (torchvision keys).
  std::function<PretrainedReport(CalibrationNet& net, const fs::path& file)> load_rgb_pretrained;
  /// Optional: load the authors' published checkpoint into a network of this architecture.
  std::function<PretrainedReport(CalibrationNet& net, const fs::path& file)> load_official;
  /// With load_official: the key map it applies (file key -> our name), for import-weights.
  std::function<std::optional<std::string>(const std::string& key)> official_key_map;
  /// With load_official: the architecture settings (YAML map text) of a network that runs
  /// published weights as their authors' code does (LCCNet: "{official_io: true}").
  std::string official_options = "{}";
};

class ArchitectureRegistry {
 public:
  static ArchitectureRegistry& instance();
  void add(Architecture architecture);
  bool has(const std::string& name) const;
  /// Throws ConfigError listing the known names when `name` is unknown.
  const Architecture& get(const std::string& name) const;
  std::vector<std::string> names() const;

 private:
  std::vector<Architecture> architectures_;
};

/// Throws ConfigError naming the architecture and the presets it has.
void check_preset(const Architecture& architecture, const std::string& preset);

/// The resolved settings (JSON object text, "{}" for an architecture without settings) of
/// `options`, a YAML map or null. Throws ConfigError for unknown keys or bad values, and for
/// any key when the architecture takes no settings.
std::string resolve_architecture_options(const Architecture& architecture,
                                         const YAML::Node& options);

/// The input pipeline of `architecture` at `preset` with `options` (resolved JSON text, as in
/// CheckpointMeta::architecture_options, or "{}").
PreprocessSettings preprocess_settings(const Architecture& architecture, const std::string& preset,
                                       const std::string& options = "{}");

/// A network of `architecture` at `preset` with `options` (a YAML map, null, or resolved JSON
/// text parsed as YAML), through create_with_options when there are settings.
std::shared_ptr<CalibrationNet> create_network(const Architecture& architecture,
                                               const std::string& preset,
                                               const YAML::Node& options = {});

}  // namespace calibench::learning
