
#include "calibench/calibnet/calibnet.hpp"
#include "calibench/core/error.hpp"
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/device.hpp"
#include "calibench/learning/options.hpp"
#include "calibench/learning/pretrained.hpp"

namespace calibench::calibnet {

CalibNetMethod::CalibNetMethod(learning::LearnedMethodSettings settings, int iterations)
    : settings_(std::move(settings)), iterations_(iterations) {
  if (iterations_ < 1) {
    throw ConfigError("calibnet: 'iterations' must be at least 1, got " +
                      std::to_string(iterations_));
  }
  learning::set_torch_threads(settings_.threads);
  estimator_ = std::make_shared<learning::Estimator>(learning::Estimator::load(
      settings_.weights, learning::select_device(settings_.device), "calibnet", settings_.preset));
}

std::unique_ptr<CalibNetMethod> CalibNetMethod::from_yaml(const YAML::Node& config) {
  // `iterations` is CalibNet's own key; everything else is the learned method's.
  YAML::Node rest = config.IsNull() ? YAML::Node(YAML::NodeType::Map) : YAML::Clone(config);
  int iterations = 1;
  if (rest.IsMap() && rest["iterations"]) {
    try {
      iterations = rest["iterations"].as<int>();
    } catch (const YAML::Exception&) {
      throw ConfigError("calibnet: 'iterations' must be an integer");
    }
    rest.remove("iterations");
  }
  return std::make_unique<CalibNetMethod>(
      learning::LearnedMethodSettings::from_yaml(rest, "calibnet"), iterations);
}

YAML::Node CalibNetMethod::settings() const {
  YAML::Node node = settings_.to_yaml();
  node["iterations"] = iterations_;
  return node;
}

methods::Estimate CalibNetMethod::estimate(const Frame& frame, const SE3& T_init,
                                           const methods::Context& context) {
  methods::Estimate estimate;
  learning::record_trained_range(*estimator_, estimate);
  SE3 T_current = T_init;
  for (int pass = 0; pass < iterations_; ++pass) {
    if (context.cancelled()) {
      estimate.ok = false;
      estimate.failure_reason = "cancelled";
      break;
    }
    // Each pass re-projects the scan with the current estimate: the corrected depth map.
    for (const auto& stage : estimator_->run(frame, T_current)) {
      if (stage.n_lidar_pixels < settings_.min_lidar_pixels) {
        estimate.ok = false;
        estimate.failure_reason = "calibnet: only " + std::to_string(stage.n_lidar_pixels) +
                                  " LiDAR pixels in " + stage.name + " (need " +
                                  std::to_string(settings_.min_lidar_pixels) + ")";
        estimate.T_est = T_current;
        return estimate;
      }
      T_current = stage.T_est;
      methods::StageResult result;
      result.name =
          iterations_ > 1 ? "pass" + std::to_string(pass + 1) + "-" + stage.name : stage.name;
      result.T_est = stage.T_est;
      result.seconds = stage.seconds;
      estimate.stages.push_back(result);
      estimate.diagnostics[result.name + ".network_seconds"] = stage.network_seconds;
    }
    ++estimate.iterations;
  }
  estimate.T_est = T_current;
  return estimate;
}

LossSettings loss_settings_from_yaml(const YAML::Node& options, std::string* resolved) {
  LossSettings s;
  learning::OptionReader r(options, "calibnet");
  r.read("alpha", s.alpha);
  r.read("beta", s.beta);
  r.read("chamfer_max_points", s.chamfer_max_points);
  r.read("photometric_depth_scale_m", s.photometric_depth_scale_m);
  r.read("min_depth_m", s.transformer.min_depth_m);
  r.read("earth_movers", s.earth_movers);
  r.read("emd_max_points", s.emd_max_points);
  r.read("emd_blur_m", s.emd_blur_m);
  const std::string text = r.finish();
  if (!(s.alpha >= 0.0) || !(s.beta >= 0.0)) {
    throw ConfigError("calibnet settings: alpha and beta must be >= 0");
  }
  if (s.chamfer_max_points < 1 || s.emd_max_points < 1) {
    throw ConfigError(
        "calibnet settings: chamfer_max_points and emd_max_points must be at least 1");
  }
  if (!(s.emd_blur_m > 0.0)) throw ConfigError("calibnet settings: emd_blur_m must be > 0");
  if (!(s.photometric_depth_scale_m > 0.0) || !(s.transformer.min_depth_m > 0.0)) {
    throw ConfigError("calibnet settings: photometric_depth_scale_m and min_depth_m must be > 0");
  }
  if (resolved != nullptr) *resolved = text;
  return s;
}

void register_calibnet_method(methods::MethodRegistry& registry) {
  auto& architectures = learning::ArchitectureRegistry::instance();
  if (!architectures.has("calibnet")) {
    learning::Architecture a;
    a.name = "calibnet";
    a.description =
        "CalibNet (Iyer et al. 2018): ResNet-18 RGB + half-width depth branch, "
        "so(3) head, 3D spatial transformer losses";
    a.create = [](const std::string& preset) -> std::shared_ptr<learning::CalibrationNet> {
      return std::make_shared<CalibNetImpl>(CalibNetConfig::preset_config(preset));
    };
    a.resolve_options = [](const YAML::Node& options) {
      std::string resolved;
      loss_settings_from_yaml(options, &resolved);
      return resolved;
    };
    a.create_with_options =
        [](const std::string& preset,
           const YAML::Node& options) -> std::shared_ptr<learning::CalibrationNet> {
      return std::make_shared<CalibNetImpl>(CalibNetConfig::preset_config(preset),
                                            loss_settings_from_yaml(options));
    };
    a.preprocess = [](const std::string& preset) {
      return CalibNetConfig::preset_config(preset).preprocess();
    };
    a.load_rgb_pretrained = [](learning::CalibrationNet& net, const learning::fs::path& file) {
      return learning::apply_state_dict(net, learning::read_state_dict(file),
                                        learning::torchvision_resnet_map("rgb."), false, "rgb.",
                                        file.string());
    };
    architectures.add(std::move(a));
  }
  registry.add("calibnet",
               "CalibNet (Iyer et al., IROS 2018); weights: a checkpoint or ladder manifest, "
               "iterations: passes on the re-projected depth map",
               [](const YAML::Node& config) -> std::unique_ptr<methods::Method> {
                 return CalibNetMethod::from_yaml(config);
               });
}

}  // namespace calibench::calibnet
