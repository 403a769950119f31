#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/lccnet/lccnet.hpp"
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/learned_method.hpp"
#include "calibench/learning/options.hpp"

namespace calibench::lccnet {

namespace {

bool starts_with(const std::string& s, const std::string& prefix) {
  return s.rfind(prefix, 0) == 0;
}

learning::PretrainedReport load_rgb(learning::CalibrationNet& net, const fs::path& file) {
  const learning::StateDict state = learning::read_state_dict(file);
  return learning::apply_state_dict(net, state, learning::torchvision_resnet_map("rgb."), true,
                                    "rgb.", file.string());
}

learning::PretrainedReport load_official(learning::CalibrationNet& net, const fs::path& file) {
  const learning::StateDict state = learning::read_state_dict(file);
  return learning::apply_state_dict(net, state, official_key_map(), true, "", file.string());
}

}  // namespace

LCCNetOptions LCCNetOptions::from_yaml(const YAML::Node& options, std::string* resolved) {
  LCCNetOptions o;
  learning::OptionReader r(options, "lccnet");
  r.read("lambda_T", o.loss.lambda_T);
  r.read("lambda_P", o.loss.lambda_P);
  r.read("translation_weight", o.loss.translation_weight);
  r.read("rotation_weight", o.loss.rotation_weight);
  r.read("dropout", o.dropout);
  r.read("official_io", o.official_io);
  const std::string text = r.finish();
  for (const auto& [key, v] : {std::pair<const char*, double>{"lambda_T", o.loss.lambda_T},
                               {"lambda_P", o.loss.lambda_P},
                               {"translation_weight", o.loss.translation_weight},
                               {"rotation_weight", o.loss.rotation_weight}}) {
    if (!(v >= 0.0)) throw ConfigError(fmt::format("lccnet settings: '{}' must be >= 0", key));
  }
  if (!(o.dropout >= 0.0 && o.dropout < 1.0)) {
    throw ConfigError("lccnet settings: 'dropout' must be in [0, 1)");
  }
  if (resolved != nullptr) *resolved = text;
  return o;
}

learning::KeyMap official_key_map() {
  return [](const std::string& key_in) -> std::optional<std::string> {
    std::string key = key_in;
    if (starts_with(key, "module.")) key = key.substr(7);  // saved from nn.DataParallel
    const std::string rgb_prefix = "net_encoder.encoder.";
    if (starts_with(key, rgb_prefix)) {
      const std::string rest = key.substr(rgb_prefix.size());
      if (starts_with(rest, "fc.")) return std::nullopt;  // ImageNet classifier, unused
      return "rgb." + rest;
    }
    if (starts_with(key, "conv1_lidar.")) return "lidar.conv1." + key.substr(12);
    for (int n = 1; n <= 4; ++n) {
      const std::string p = fmt::format("layer{}_lidar.", n);
      if (starts_with(key, p)) return fmt::format("lidar.layer{}.", n) + key.substr(p.size());
    }
    for (int k = 0; k <= 4; ++k) {
      const std::string p =
          fmt::format("conv6_{}.0.", k);  // myconv = Sequential(Conv2d, LeakyReLU)
      if (starts_with(key, p)) return fmt::format("aggregation{}.", k) + key.substr(p.size());
    }
    const std::pair<const char*, const char*> heads[] = {{"fc1_trasl.", "fc_translation1."},
                                                         {"fc1_rot.", "fc_rotation1."},
                                                         {"fc2_trasl.", "fc_translation2."},
                                                         {"fc2_rot.", "fc_rotation2."},
                                                         {"fc1.", "fc1."}};
    for (const auto& [theirs, ours] : heads) {
      if (starts_with(key, theirs)) return ours + key.substr(std::string(theirs).size());
    }
    // Modules the official forward pass never runs with its pretrained encoder and
    // use_feat_from = 1: the from-scratch RGB branch and the finer PWC levels.
    for (const char* unused :
         {"conv1_rgb.", "layer1_rgb.", "layer2_rgb.", "layer3_rgb.", "layer4_rgb.", "conv5_",
          "conv4_", "conv3_", "conv2_", "predict_flow", "deconv", "upfeat", "dc_conv"}) {
      if (starts_with(key, unused)) return std::nullopt;
    }
    return key_in;  // unknown: reported as unexpected (strict loading refuses the file)
  };
}

void register_lccnet_method(methods::MethodRegistry& registry) {
  learning::Architecture arch;
  arch.name = "lccnet";
  arch.description = "LCCNet (Lv et al. 2021): ResNet-18 branches, cost volume, quaternion head";
  arch.presets = {"paper", "small", "lean", "lean-unpooled", "tiny"};
  arch.create = [](const std::string& preset) -> std::shared_ptr<learning::CalibrationNet> {
    return std::make_shared<LCCNetImpl>(LCCNetConfig::preset_config(preset));
  };
  arch.resolve_options = [](const YAML::Node& options) {
    std::string resolved;
    LCCNetOptions::from_yaml(options, &resolved);
    return resolved;
  };
  arch.create_with_options =
      [](const std::string& preset,
         const YAML::Node& options) -> std::shared_ptr<learning::CalibrationNet> {
    const LCCNetOptions o = LCCNetOptions::from_yaml(options);
    LCCNetConfig config = LCCNetConfig::preset_config(preset);
    config.dropout = o.dropout;
    config.official_io = o.official_io;
    return std::make_shared<LCCNetImpl>(config, o.loss);
  };
  arch.preprocess = [](const std::string& preset) {
    const LCCNetConfig c = LCCNetConfig::preset_config(preset);
    learning::PreprocessSettings s;
    s.input_width = c.input_width;
    s.input_height = c.input_height;
    return s;
  };
  arch.preprocess_with_options = [preprocess = arch.preprocess](const std::string& preset,
                                                                const YAML::Node& options) {
    learning::PreprocessSettings s = preprocess(preset);
    if (LCCNetOptions::from_yaml(options).official_io) {
      s.resize = learning::ResizeMode::kOfficialLCCNet;
      s.max_depth_m = 1e9;  // the public code keeps every depth (max_depth 80 only divides)
    }
    return s;
  };
  arch.load_rgb_pretrained = load_rgb;
  arch.load_official = load_official;
  arch.official_key_map = official_key_map();
  arch.official_options = "{official_io: true}";
  learning::ArchitectureRegistry::instance().add(arch);
  learning::register_learned_method(registry, "lccnet", arch.description);
}

}  // namespace calibench::lccnet
