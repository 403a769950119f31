#pragma once
// Registry of learned architectures by name ("lccnet", "regnet", "calibnet"). The trainer,
// the checkpoint loader, the ladder and the generic learned Method build networks through it,
// so a new architecture plugs in by calling ArchitectureRegistry::instance().add(...) from its
// module's register function.
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "calibench/learning/net.hpp"
#include "calibench/learning/preprocess.hpp"

namespace calibench::learning {

namespace fs = std::filesystem;

struct PretrainedReport;  // pretrained.hpp

struct Architecture {
  std::string name;         ///< "lccnet"
  std::string description;  ///< one line, for `calibench methods`
  std::vector<std::string> presets = {"paper", "small", "tiny"};
  /// Build an untrained network for a preset. Throws ConfigError for an unknown preset.
  std::function<std::shared_ptr<CalibrationNet>(const std::string& preset)> create;
  /// The input pipeline the preset expects (input size, depth encoding, ...).
  std::function<PreprocessSettings(const std::string& preset)> preprocess;
  /// The loss needs LossTarget::lidar_gt (a depth image projected with T_gt; CalibNet).
  bool needs_gt_depth = false;
  /// Optional: load the RGB branch from an ImageNet ResNet-18 file (torchvision keys).
  std::function<PretrainedReport(CalibrationNet& net, const fs::path& file)> load_rgb_pretrained;
  /// Optional: load the authors' published checkpoint into a network of this architecture.
  std::function<PretrainedReport(CalibrationNet& net, const fs::path& file)> load_official;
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

}  // namespace calibench::learning
