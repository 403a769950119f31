#pragma once
// The generic calibench::methods::Method for every learned architecture. Config (YAML):
//   weights: PATH     # a checkpoint or a ladder manifest; `reference` (the default) is the
//                     # ladder calibench ships in weights/, sha256-checked (reference.hpp)
//   preset: NAME      # optional; must match the checkpoint's preset
//   device: auto      # cpu | cuda | cuda:N | auto
//   threads: 0        # LibTorch intra-op threads, 0 = default
//   min_lidar_pixels: 10   # fewer projected pixels in a stage -> ok = false (LCCNet skips
//                          # frames with 10 or fewer points)
// Unknown keys are rejected. estimate() records each stage's output and time, and its
// provenance names the weights file and its sha256.
#include <memory>
#include <string>

#include <yaml-cpp/yaml.h>

#include "calibench/learning/ladder.hpp"
#include "calibench/methods/method.hpp"

namespace calibench::learning {

struct LearnedMethodSettings {
  std::string weights = "reference";
  std::string preset;  ///< empty: take the checkpoint's
  std::string device = "auto";
  int threads = 0;
  std::size_t min_lidar_pixels = 10;
  /// Throws ConfigError naming an unknown key or a bad value.
  static LearnedMethodSettings from_yaml(const YAML::Node& config, const std::string& method);
  YAML::Node to_yaml() const;
};

class LearnedMethod : public methods::Method {
 public:
  LearnedMethod(std::string architecture, LearnedMethodSettings settings);
  std::string name() const override { return architecture_; }
  YAML::Node settings() const override { return settings_.to_yaml(); }
  methods::Estimate estimate(const Frame& frame, const SE3& T_init,
                             const methods::Context& context) override;
  const Estimator& estimator() const { return *estimator_; }
  /// The weights file that was loaded (the reference ladder resolved) and its sha256.
  const fs::path& weights_file() const { return weights_file_; }
  const std::string& weights_sha256() const { return weights_sha256_; }

 private:
  std::string architecture_;
  LearnedMethodSettings settings_;
  std::shared_ptr<Estimator> estimator_;
  fs::path weights_file_;
  std::string weights_sha256_;
  std::string weights_source_;  ///< "reference" or "user"
};

/// Register method `architecture` (which must be in the ArchitectureRegistry when the method
/// is created) with the method registry.
/// Writes the range the estimator's first stage was trained for into the estimate's
/// diagnostics (`trained_max_rotation_deg`, `trained_max_translation_m`), so a report can say
/// when a start lies outside what the networks learned.
void record_trained_range(const Estimator& estimator, methods::Estimate& estimate);

void register_learned_method(methods::MethodRegistry& registry, const std::string& architecture,
                             const std::string& description);

}  // namespace calibench::learning
