// Reading a sweep spec: every field checked, with errors naming the file, line and field,
// before any work starts. The spec's value types are in spec_values.cpp, its JSON form in
// spec_json.cpp.
#include "calibench/validate/spec.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/yaml_reader.hpp"
#include "calibench/validate/generation.hpp"

namespace calibench::validate {

namespace {

// Error context: core's YAML reader, whose errors read "spec.yaml:12: 'methods[1].name': ...".
struct Where {
  YamlReader reader;
  explicit Where(const std::string& source)
      : reader(source, YamlReader::Errors::kConfig), file(source) {}
  std::string file;
  std::string at(const YAML::Node& node, const std::string& field) const {
    const int line = node.Mark().line;
    return line >= 0 ? fmt::format("{}:{}: '{}'", reader.source(), line + 1, field)
                     : fmt::format("{}: '{}'", reader.source(), field);
  }
};

void require_map(const YAML::Node& node, const Where& w, const std::string& field) {
  w.reader.require_map(node, field);
}

void check_keys(const YAML::Node& node, const Where& w, const std::string& field,
                const std::set<std::string>& allowed) {
  w.reader.check_keys(node, field, std::vector<std::string>(allowed.begin(), allowed.end()));
}

// A scalar of type T, the error saying what was `expected` in the spec's words.
template <typename T>
T scalar(const YAML::Node& node, const Where& w, const std::string& field, const char* expected) {
  try {
    if (!node.IsScalar()) throw YAML::Exception(node.Mark(), "not a scalar");
    return node.as<T>();
  } catch (const YAML::Exception&) {
    w.reader.fail(node, field, fmt::format("must be {}", expected));
  }
}

fs::path resolve(const fs::path& base, const std::string& p) {
  const fs::path path(p);
  if (path.is_absolute() || base.empty()) return path;
  return base / path;
}

std::vector<DecalibRange> parse_ranges(const YAML::Node& node, const Where& w) {
  std::vector<DecalibRange> out;
  auto add_named = [&](const std::string& text, const YAML::Node& at) {
    if (text == "lccnet-ladder") {
      for (const auto& r : lccnet_ladder()) out.push_back(r);
    } else if (text == "paper-ranges") {
      for (const auto& r : paper_ranges()) out.push_back(r);
    } else {
      try {
        out.push_back(DecalibRange::parse(text));
      } catch (const ConfigError& e) {
        throw ConfigError(fmt::format("{}: {}", w.at(at, "ranges"), e.what()));
      }
    }
  };
  if (node.IsScalar()) {
    add_named(node.as<std::string>(), node);
  } else if (node.IsSequence()) {
    for (const auto& item : node) {
      if (item.IsSequence() && item.size() == 2) {
        out.push_back(DecalibRange::from_deg_m(scalar<double>(item[0], w, "ranges", "degrees"),
                                               scalar<double>(item[1], w, "ranges", "metres")));
      } else {
        add_named(scalar<std::string>(item, w, "ranges", "a range such as 10deg/0.5m"), item);
      }
    }
  } else {
    throw ConfigError(w.at(node, "ranges") + " must be a list of ranges such as [10deg/0.5m]");
  }
  if (out.empty()) throw ConfigError(w.at(node, "ranges") + " is empty: list at least one range");
  std::set<std::string> labels;
  for (const auto& r : out) {
    if (r.max_rotation_rad <= 0 && r.max_translation_m <= 0)
      throw ConfigError(fmt::format("{}: range '{}' is empty (0 deg and 0 m): nothing to sample",
                                    w.at(node, "ranges"), r.label()));
    if (!labels.insert(r.label()).second)
      throw ConfigError(
          fmt::format("{}: range '{}' is listed twice", w.at(node, "ranges"), r.label()));
  }
  return out;
}

DatasetSpec parse_dataset(const YAML::Node& node, const Where& w, const fs::path& base,
                          const std::string& field) {
  require_map(node, w, field);
  check_keys(node, w, field, {"label", "domain", "path", "frames", "generate"});
  DatasetSpec d;
  if (!node["path"]) throw ConfigError(w.at(node, field) + " needs a 'path'");
  d.path = resolve(base, scalar<std::string>(node["path"], w, field + ".path", "a path"));
  d.label = node["label"] ? scalar<std::string>(node["label"], w, field + ".label", "a string")
                          : d.path.filename().string();
  if (d.label.empty() || d.label.find('|') != std::string::npos)
    throw ConfigError(w.at(node, field + ".label") + " must be non-empty and contain no '|'");
  if (!node["domain"]) throw ConfigError(w.at(node, field) + " needs a 'domain' (sim or real)");
  d.domain = scalar<std::string>(node["domain"], w, field + ".domain", "sim or real");
  if (d.domain != "sim" && d.domain != "real")
    throw ConfigError(fmt::format("{} is '{}': expected sim or real",
                                  w.at(node["domain"], field + ".domain"), d.domain));
  if (const YAML::Node g = node["generate"]) {
    if (d.domain != "sim")
      throw ConfigError(w.at(g, field + ".generate") + " belongs to a sim dataset only");
    d.generate = resolve_generate_settings(yaml_to_json(g), w.at(g, field));
  }
  if (const YAML::Node f = node["frames"]) {
    if (f.IsSequence()) {
      d.explicit_frames = true;
      for (const auto& i : f) {
        const long v = scalar<long>(i, w, field + ".frames", "a frame index");
        if (v < 0) throw ConfigError(w.at(i, field + ".frames") + " must be non-negative");
        d.frames.push_back(static_cast<std::size_t>(v));
      }
      if (d.frames.empty()) throw ConfigError(w.at(f, field + ".frames") + " is empty");
    } else if (f.IsMap()) {
      check_keys(f, w, field + ".frames", {"first", "count", "step"});
      auto get = [&](const char* k, long dflt) {
        if (!f[k]) return dflt;
        const long v = scalar<long>(f[k], w, field + ".frames." + k, "an integer");
        if (v < 0) throw ConfigError(w.at(f[k], field + ".frames." + k) + " must be >= 0");
        return v;
      };
      d.first = static_cast<std::size_t>(get("first", 0));
      d.count = static_cast<std::size_t>(get("count", 0));
      d.step = static_cast<std::size_t>(get("step", 1));
      if (d.step == 0) throw ConfigError(w.at(f, field + ".frames.step") + " must be >= 1");
    } else if (!(f.IsScalar() && f.as<std::string>() == "all")) {
      throw ConfigError(w.at(f, field + ".frames") +
                        " must be 'all', a list of indices or {first, count, step}");
    }
  }
  return d;
}

/// `base`: the spec's folder as written (empty for a spec in the working folder or from a
/// string); `spec_dir`: the same made absolute (empty for a spec from a string).
MethodSpec parse_method(const YAML::Node& node, const Where& w, const fs::path& base,
                        const fs::path& spec_dir, const std::string& field) {
  MethodSpec m;
  if (node.IsScalar()) {
    m.name = node.as<std::string>();
    m.label = m.name;
    return m;
  }
  require_map(node, w, field);
  check_keys(node, w, field,
             {"name", "label", "settings", "weights", "joint_frames", "knows_range", "ranges",
              "refine", "refine_settings"});
  if (!node["name"]) throw ConfigError(w.at(node, field) + " needs a 'name'");
  m.name = scalar<std::string>(node["name"], w, field + ".name", "a method name");
  m.label =
      node["label"] ? scalar<std::string>(node["label"], w, field + ".label", "a string") : m.name;
  if (m.label.empty() || m.label.find('|') != std::string::npos)
    throw ConfigError(w.at(node, field + ".label") + " must be non-empty and contain no '|'");
  if (node["joint_frames"]) {
    m.joint_frames =
        scalar<int>(node["joint_frames"], w, field + ".joint_frames", "an integer in [1, 64]");
    if (m.joint_frames < 1 || m.joint_frames > 64)
      throw ConfigError(w.at(node["joint_frames"], field + ".joint_frames") +
                        " must be an integer in [1, 64]");
  }
  if (node["knows_range"])
    m.knows_range = scalar<bool>(node["knows_range"], w, field + ".knows_range", "true or false");
  if (node["refine"])
    m.refine = scalar<std::string>(node["refine"], w, field + ".refine",
                                   "a method name such as edges or mutual_info");
  if (const YAML::Node r = node["refine_settings"]) {
    if (m.refine.empty())
      throw ConfigError(w.at(r, field + ".refine_settings") + " needs a 'refine' method");
    if (!r.IsMap() && !r.IsNull())
      throw ConfigError(w.at(r, field + ".refine_settings") + " must be a mapping");
    m.refine_config = YAML::Clone(r);
  }
  m.config = node["settings"] ? YAML::Clone(node["settings"]) : YAML::Node(YAML::NodeType::Map);
  if (!m.config.IsMap() && !m.config.IsNull())
    throw ConfigError(w.at(node["settings"], field + ".settings") + " must be a mapping");
  // A weights path is taken from the spec's folder; `reference` (the weights calibench ships,
  // the learned methods' default) is a name, not a path.
  const auto resolve_weights = [&](const std::string& text) {
    return text == "reference" ? text : resolve(base, text).string();
  };
  if (node["weights"]) {
    if (m.config.IsNull()) m.config = YAML::Node(YAML::NodeType::Map);
    if (m.config["weights"])
      throw ConfigError(w.at(node, field) + ": give 'weights' once (beside or inside settings)");
    m.config["weights"] =
        resolve_weights(scalar<std::string>(node["weights"], w, field + ".weights", "a path"));
  } else if (m.config.IsMap() && m.config["weights"]) {
    m.config["weights"] = resolve_weights(m.config["weights"].as<std::string>());
  }
  // An external method's workers run in its `cwd`, relative to the spec's folder, which is
  // also the default: `command: [python3, my_method.py]` finds the script beside the spec
  // wherever calibench is started (and a relative program path is taken from there too).
  if (m.name == "external" && !spec_dir.empty() && (m.config.IsMap() || m.config.IsNull())) {
    if (m.config.IsNull()) m.config = YAML::Node(YAML::NodeType::Map);
    const YAML::Node cwd = m.config["cwd"];
    const std::string rel = cwd ? scalar<std::string>(cwd, w, field + ".settings.cwd", "a folder")
                                : std::string(".");
    fs::path folder = resolve(spec_dir, rel).lexically_normal();
    if (!folder.has_filename()) folder = folder.parent_path();  // "dir/." -> "dir"
    m.config["cwd"] = folder.string();
  }
  return m;
}

RobustnessSpec parse_robustness(const YAML::Node& node, const Where& w) {
  require_map(node, w, "robustness");
  check_keys(node, w, "robustness", {"parameter", "values", "datasets", "mode"});
  RobustnessSpec r;
  if (!node["parameter"]) throw ConfigError(w.at(node, "robustness") + " needs a 'parameter'");
  try {
    r.parameter = parse_robustness_param(
        scalar<std::string>(node["parameter"], w, "robustness.parameter", "a parameter name"));
  } catch (const ConfigError& e) {
    throw ConfigError(
        fmt::format("{}: {}", w.at(node["parameter"], "robustness.parameter"), e.what()));
  }
  if (!node["values"] || !node["values"].IsSequence() || node["values"].size() == 0)
    throw ConfigError(w.at(node, "robustness.values") + " must be a non-empty list of numbers");
  std::set<double> seen;
  for (const auto& v : node["values"]) {
    const double x = scalar<double>(v, w, "robustness.values", "a number");
    // A time offset may be negative (the camera early); every other value is a magnitude.
    if (!std::isfinite(x) || (x < 0 && r.parameter != RobustnessParam::kTimeOffset))
      throw ConfigError(w.at(v, "robustness.values") + " must be finite and non-negative");
    if (!seen.insert(x).second)
      throw ConfigError(
          fmt::format("{}: value {:g} is listed twice", w.at(v, "robustness.values"), x));
    r.values.push_back(x);
  }
  if (r.parameter == RobustnessParam::kRayDropRate)
    for (double x : r.values)
      if (x >= 1)
        throw ConfigError(w.at(node["values"], "robustness.values") +
                          ": a ray-drop rate must be below 1");
  if (r.parameter == RobustnessParam::kSceneDensity)
    for (double x : r.values)
      if (x > 3)
        throw ConfigError(w.at(node["values"], "robustness.values") +
                          ": a scene density must be in [0, 3]");
  if (r.parameter == RobustnessParam::kTimeOffset)
    for (double x : r.values)
      if (std::abs(x) > 1)
        throw ConfigError(w.at(node["values"], "robustness.values") +
                          ": a time offset must be within [-1, 1] s");
  r.regenerate = !is_load_time(r.parameter);
  if (const YAML::Node m = node["mode"]) {
    const std::string mode = scalar<std::string>(m, w, "robustness.mode", "load or regenerate");
    if (mode != "load" && mode != "regenerate")
      throw ConfigError(w.at(m, "robustness.mode") + " must be load or regenerate");
    r.regenerate = mode == "regenerate";
  }
  if (!r.regenerate && !is_load_time(r.parameter))
    throw ConfigError(
        fmt::format("{}: '{}' cannot be applied to loaded frames; use mode: "
                    "regenerate",
                    w.at(node, "robustness.mode"), to_string(r.parameter)));
  if (r.regenerate && !has_generator_field(r.parameter))
    throw ConfigError(fmt::format(
        "{}: '{}' has no field in the generator's settings (GenerateSettings), so it cannot be "
        "regenerated{}",
        w.at(node, "robustness.parameter"), to_string(r.parameter),
        is_load_time(r.parameter) ? "; use mode: load" : ""));
  if (const YAML::Node d = node["datasets"]) {
    if (!d.IsSequence()) throw ConfigError(w.at(d, "robustness.datasets") + " must be a list");
    for (const auto& l : d)
      r.datasets.push_back(scalar<std::string>(l, w, "robustness.datasets", "a dataset label"));
  }
  return r;
}

}  // namespace

namespace {
SweepSpec parse_sweep_spec_checked(const YAML::Node& root, const fs::path& source);
}  // namespace

SweepSpec parse_sweep_spec(const YAML::Node& root, const fs::path& source) {
  // Found by fuzzing (tests/fuzz/corpus/sweep_spec/invalid_utf8): text that is not UTF-8 made
  // the JSON side (manifest, generator settings) throw its own type_error. Every such error is
  // a ConfigError naming the file.
  try {
    return parse_sweep_spec_checked(root, source);
  } catch (const nlohmann::json::exception& e) {
    throw ConfigError(fmt::format("{}: {}", source.empty() ? "sweep spec" : source.string(),
                                  std::string(e.what()).find("UTF-8") != std::string::npos
                                      ? "the spec holds text that is not valid UTF-8"
                                      : e.what()));
  } catch (const YAML::Exception& e) {
    throw ConfigError(fmt::format("{}: line {}: {}",
                                  source.empty() ? "sweep spec" : source.string(),
                                  e.mark.line + 1, e.msg));
  }
}

namespace {

void parse_seed_and_trials(const YAML::Node& root, const Where& w, SweepSpec& spec) {
  if (root["seed"]) {
    const long long seed = scalar<long long>(root["seed"], w, "seed", "a non-negative integer");
    if (seed < 0) throw ConfigError(w.at(root["seed"], "seed") + " must be non-negative");
    spec.seed = static_cast<std::uint64_t>(seed);
  }
  if (root["trials_per_frame"]) {
    spec.trials_per_frame =
        scalar<int>(root["trials_per_frame"], w, "trials_per_frame", "a positive integer");
    if (spec.trials_per_frame < 1)
      throw ConfigError(w.at(root["trials_per_frame"], "trials_per_frame") + " must be >= 1");
  }
}

// `protocols:`, one name or a list of distinct names.
std::vector<DecalibProtocol> parse_protocols(const YAML::Node& p, const Where& w) {
  std::vector<DecalibProtocol> protocols;
  const auto add = [&](const YAML::Node& item) {
    try {
      protocols.push_back(
          parse_protocol(scalar<std::string>(item, w, "protocols", "a protocol name")));
    } catch (const ConfigError& e) {
      throw ConfigError(fmt::format("{}: {}", w.at(item, "protocols"), e.what()));
    }
  };
  if (p.IsSequence()) {
    for (const auto& item : p) add(item);
  } else {
    add(p);
  }
  if (protocols.empty()) throw ConfigError(w.at(p, "protocols") + " is empty");
  std::set<std::string> names;
  for (auto pr : protocols)
    if (!names.insert(to_string(pr)).second)
      throw ConfigError(
          fmt::format("{}: protocol '{}' is listed twice", w.at(p, "protocols"), to_string(pr)));
  return protocols;
}

// The index of range `r` in `ranges` (by label), appending it if it is new.
std::size_t range_index(std::vector<DecalibRange>& ranges, const DecalibRange& r) {
  for (std::size_t k = 0; k < ranges.size(); ++k)
    if (ranges[k].label() == r.label()) return k;
  ranges.push_back(r);
  return ranges.size() - 1;
}

// What the method entries say about ranges, beside the spec's top-level list.
struct MethodRanges {
  std::vector<std::vector<DecalibRange>> per_method;  // each entry's own `ranges:` (or empty)
  bool any = false;                                   // some entry has its own `ranges:`
  std::size_t n_top = 0;                              // how many ranges the top-level list has
};

// Ranges: the top-level list, then any range that only a method entry lists (`ranges:` on
// the entry), in order of first appearance.
MethodRanges parse_spec_ranges(const YAML::Node& root, const Where& w, SweepSpec& spec) {
  MethodRanges mr;
  if (root["methods"] && root["methods"].IsSequence())
    for (const auto& mnode : root["methods"]) {
      mr.per_method.emplace_back();
      if (mnode.IsMap() && mnode["ranges"]) {
        mr.per_method.back() = parse_ranges(mnode["ranges"], w);
        mr.any = true;
      }
    }
  if (root["ranges"]) {
    spec.ranges = parse_ranges(root["ranges"], w);
  } else if (!mr.any || std::any_of(mr.per_method.begin(), mr.per_method.end(),
                                    [](const auto& r) { return r.empty(); })) {
    throw ConfigError(w.file +
                      ": the spec needs 'ranges' (or every method entry its own 'ranges')");
  }
  mr.n_top = spec.ranges.size();
  for (const auto& list : mr.per_method)
    for (const auto& r : list) range_index(spec.ranges, r);
  return mr;
}

// `datasets:`, with distinct labels; returns the labels.
std::set<std::string> parse_datasets(const YAML::Node& root, const Where& w, const fs::path& base,
                                     SweepSpec& spec) {
  if (!root["datasets"] || !root["datasets"].IsSequence() || root["datasets"].size() == 0)
    throw ConfigError(w.file + ": the spec needs a non-empty list 'datasets'");
  std::set<std::string> labels;
  for (std::size_t i = 0; i < root["datasets"].size(); ++i) {
    DatasetSpec d = parse_dataset(root["datasets"][i], w, base, fmt::format("datasets[{}]", i));
    if (!labels.insert(d.label).second)
      throw ConfigError(fmt::format("{}: dataset label '{}' is used twice",
                                    w.at(root["datasets"][i], "datasets"), d.label));
    spec.datasets.push_back(std::move(d));
  }
  return labels;
}

// `methods:`, with distinct labels, each given the indices of the ranges it runs at.
void parse_methods(const YAML::Node& root, const Where& w, const fs::path& base,
                   const fs::path& source, const MethodRanges& mr, SweepSpec& spec) {
  if (!root["methods"] || !root["methods"].IsSequence() || root["methods"].size() == 0)
    throw ConfigError(w.file + ": the spec needs a non-empty list 'methods'");
  std::set<std::string> method_labels;
  for (std::size_t i = 0; i < root["methods"].size(); ++i) {
    MethodSpec m = parse_method(root["methods"][i], w, base,
                                source.empty() ? fs::path() : fs::absolute(source).parent_path(),
                                fmt::format("methods[{}]", i));
    if (mr.any) {
      if (!mr.per_method[i].empty()) {
        for (const auto& r : mr.per_method[i]) m.ranges.push_back(range_index(spec.ranges, r));
      } else {
        for (std::size_t k = 0; k < mr.n_top; ++k) m.ranges.push_back(k);
      }
    }
    if (!method_labels.insert(m.label).second)
      throw ConfigError(fmt::format("{}: method label '{}' is used twice; give one a 'label'",
                                    w.at(root["methods"][i], "methods"), m.label));
    spec.methods.push_back(std::move(m));
  }
}

std::vector<SuccessThreshold> parse_success_thresholds(const YAML::Node& t, const Where& w) {
  if (!t.IsSequence() || t.size() == 0)
    throw ConfigError(w.at(t, "success_thresholds") + " must be a non-empty list");
  std::vector<SuccessThreshold> thresholds;
  for (const auto& item : t) {
    try {
      thresholds.push_back(SuccessThreshold::parse(
          scalar<std::string>(item, w, "success_thresholds", "a threshold such as 1deg/2.5cm")));
    } catch (const ConfigError& e) {
      throw ConfigError(fmt::format("{}: {}", w.at(item, "success_thresholds"), e.what()));
    }
  }
  return thresholds;
}

SweepSpec parse_sweep_spec_checked(const YAML::Node& root, const fs::path& source) {
  const Where w(source.empty() ? std::string("sweep spec") : source.string());
  if (!root.IsMap()) throw ConfigError(w.file + ": the spec must be a YAML mapping");
  check_keys(root, w, "spec",
             {"seed", "trials_per_frame", "protocols", "ranges", "datasets", "methods",
              "success_thresholds", "robustness"});
  SweepSpec spec;
  spec.source = source;
  const fs::path base = source.empty() ? fs::path() : source.parent_path();
  parse_seed_and_trials(root, w, spec);
  if (const YAML::Node p = root["protocols"]) spec.protocols = parse_protocols(p, w);
  const MethodRanges method_ranges = parse_spec_ranges(root, w, spec);
  const std::set<std::string> labels = parse_datasets(root, w, base, spec);
  parse_methods(root, w, base, source, method_ranges, spec);
  if (const YAML::Node t = root["success_thresholds"])
    spec.success_thresholds = parse_success_thresholds(t, w);
  if (const YAML::Node r = root["robustness"]) {
    spec.robustness = parse_robustness(r, w);
    for (const auto& l : spec.robustness->datasets)
      if (!labels.count(l))
        throw ConfigError(
            fmt::format("{}: no dataset is labelled '{}'", w.at(r, "robustness.datasets"), l));
  }
  return spec;
}

}  // namespace

SweepSpec load_sweep_spec(const fs::path& path) {
  if (!fs::exists(path)) throw ConfigError(fmt::format("{}: sweep spec not found", path.string()));
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::Exception& e) {
    throw ConfigError(
        fmt::format("{}: line {}: not valid YAML: {}", path.string(), e.mark.line + 1, e.msg));
  }
  return parse_sweep_spec(root, path);
}

}  // namespace calibench::validate
