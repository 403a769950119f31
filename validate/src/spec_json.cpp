// The JSON form of a sweep spec (the manifest's `spec`, `calibench sweep --print-spec`) and the
// YAML-to-JSON conversion of method settings it uses.
#include "calibench/validate/spec.hpp"

#include <cmath>

namespace calibench::validate {

using nlohmann::json;

namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

}  // namespace

json yaml_to_json(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
    case YAML::NodeType::Undefined:
      return nullptr;
    case YAML::NodeType::Scalar: {
      const std::string s = node.Scalar();
      if (node.Tag() == "!") return s;  // quoted in the source: keep it a string
      long long i = 0;
      if (YAML::convert<long long>::decode(node, i)) return i;
      double d = 0;
      if (YAML::convert<double>::decode(node, d)) return d;
      bool b = false;
      if (YAML::convert<bool>::decode(node, b)) return b;
      return s;
    }
    case YAML::NodeType::Sequence: {
      json a = json::array();
      for (const auto& item : node) a.push_back(yaml_to_json(item));
      return a;
    }
    case YAML::NodeType::Map: {
      json o = json::object();
      for (const auto& kv : node) o[kv.first.as<std::string>()] = yaml_to_json(kv.second);
      return o;
    }
  }
  return nullptr;
}

json spec_to_json(const SweepSpec& spec) {
  json j;
  j["seed"] = spec.seed;
  j["trials_per_frame"] = spec.trials_per_frame;
  json protocols = json::array();
  for (auto p : spec.protocols) protocols.push_back(to_string(p));
  j["protocols"] = protocols;
  json ranges = json::array();
  for (const auto& r : spec.ranges)
    ranges.push_back({{"label", r.label()},
                      {"rot_deg", r.max_rotation_rad * kRadToDeg},
                      {"trans_m", r.max_translation_m}});
  j["ranges"] = ranges;
  json datasets = json::array();
  for (const auto& d : spec.datasets)
    datasets.push_back({{"label", d.label},
                        {"domain", d.domain},
                        {"path", d.path.string()},
                        {"frames", d.frames},
                        {"generate", d.generate}});
  j["datasets"] = datasets;
  json methods = json::array();
  for (const auto& m : spec.methods) {
    json entry = {{"name", m.name},
                  {"label", m.label},
                  {"joint_frames", m.joint_frames},
                  {"knows_range", m.knows_range},
                  {"settings", yaml_to_json(m.config)}};
    if (!m.refine.empty()) {
      entry["refine"] = m.refine;
      entry["refine_settings"] = yaml_to_json(m.refine_config);
    }
    if (!m.ranges.empty()) {
      json labels = json::array();
      for (std::size_t k : m.ranges) labels.push_back(spec.ranges.at(k).label());
      entry["ranges"] = labels;
    }
    methods.push_back(std::move(entry));
  }
  j["methods"] = methods;
  json thresholds = json::array();
  for (const auto& t : spec.success_thresholds) thresholds.push_back(t.label());
  j["success_thresholds"] = thresholds;
  if (spec.robustness) {
    j["robustness"] = {{"parameter", to_string(spec.robustness->parameter)},
                       {"values", spec.robustness->values},
                       {"datasets", spec.robustness->datasets},
                       {"mode", spec.robustness->regenerate ? "regenerate" : "load"}};
  } else {
    j["robustness"] = nullptr;
  }
  return j;
}

}  // namespace calibench::validate
