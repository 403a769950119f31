// A sweep's plan: trials in their fixed order, shards, the trial seeds, and the spec check
// (sweep_plan.hpp). Running it is sweep.cpp's.
#include "sweep_plan.hpp"

#include <algorithm>
#include <sstream>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"
#include "calibench/methods/method.hpp"
#include "calibench/methods/refined.hpp"
#include "calibench/validate/generation.hpp"

namespace calibench::validate {

namespace detail {

bool varies(const SweepSpec& spec, const DatasetSpec& d) {
  if (!spec.robustness) return false;
  const auto& labels = spec.robustness->datasets;
  if (labels.empty()) return spec.robustness->regenerate ? !d.generate.is_null() : true;
  return std::find(labels.begin(), labels.end(), d.label) != labels.end();
}

std::optional<std::string> varied_param(const SweepSpec& spec, int variant) {
  if (variant < 0) return std::nullopt;
  return to_string(spec.robustness->parameter);
}
std::optional<double> varied_value(const SweepSpec& spec, int variant) {
  if (variant < 0) return std::nullopt;
  return spec.robustness->values[static_cast<std::size_t>(variant)];
}

std::vector<std::size_t> joint_frame_indices(std::size_t index, std::size_t size, std::size_t n) {
  std::vector<std::size_t> out;
  for (std::size_t k = index + 1; k < size && out.size() + 1 < n; ++k) out.push_back(k);
  for (std::size_t k = index; k-- > 0 && out.size() + 1 < n;) out.push_back(k);
  return out;
}

std::vector<Trial> enumerate_trials(const SweepSpec& spec,
                                    const std::vector<std::unique_ptr<Dataset>>& datasets) {
  std::vector<Trial> out;
  for (std::size_t d = 0; d < spec.datasets.size(); ++d) {
    const DatasetSpec& ds = spec.datasets[d];
    std::vector<int> variants{-1};
    if (varies(spec, ds)) {
      variants.clear();
      for (std::size_t v = 0; v < spec.robustness->values.size(); ++v)
        variants.push_back(static_cast<int>(v));
    }
    for (int v : variants) {
      const std::string varied = varied_label(varied_param(spec, v), varied_value(spec, v));
      for (std::size_t f = 0; f < ds.frames.size(); ++f) {
        const std::string frame_id = datasets[d]->frame_id(ds.frames[f]);
        for (std::size_t r = 0; r < spec.ranges.size(); ++r)
          for (std::size_t p = 0; p < spec.protocols.size(); ++p)
            for (int t = 0; t < spec.trials_per_frame; ++t)
              for (std::size_t m = 0; m < spec.methods.size(); ++m) {
                if (!spec.methods[m].runs_at(r)) continue;
                Trial tr{d, v, f, r, p, t, m, {}};
                tr.key = trial_key(ds.label, frame_id, spec.methods[m].label,
                                   spec.ranges[r].label(), to_string(spec.protocols[p]), varied, t);
                out.push_back(std::move(tr));
              }
      }
    }
  }
  return out;
}

std::vector<std::unique_ptr<Dataset>> open_datasets(const SweepSpec& spec,
                                                    const DatasetOpener& opener) {
  std::vector<std::unique_ptr<Dataset>> out;
  for (const auto& d : spec.datasets) {
    auto ds = opener(d.path);
    ds->label = d.label;
    out.push_back(std::move(ds));
  }
  return out;
}

DatasetOpener default_opener(const DatasetOpener& opener) {
  if (opener) return opener;
  return [](const fs::path& p) { return open_dataset(p); };
}

}  // namespace detail

using namespace detail;

namespace {

// Whether a dataset is generated before the sweep (it has settings and no finished sequence).
bool to_generate(const DatasetSpec& d) {
  return !d.generate.is_null() && !fs::exists(d.path / "manifest.json");
}

void check_dataset_frames(DatasetSpec& d, std::size_t n) {
  if (d.explicit_frames) {
    for (std::size_t i : d.frames)
      if (i >= n)
        throw DataError(d.path.string(),
                        fmt::format("dataset '{}': frame index {} selected but it has {} frames",
                                    d.label, i, n));
  } else {
    d.frames.clear();
    if (d.first >= n && n > 0)
      throw DataError(
          d.path.string(),
          fmt::format("dataset '{}': frames.first = {} but it has {} frames", d.label, d.first, n));
    for (std::size_t i = d.first; i < n; i += d.step) {
      if (d.count > 0 && d.frames.size() >= d.count) break;
      d.frames.push_back(i);
    }
  }
  if (d.frames.empty())
    throw DataError(d.path.string(), fmt::format("dataset '{}': no frames selected", d.label));
}

}  // namespace

std::string Shard::label() const {
  return fmt::format("{}/{}", index, count);
}

Shard Shard::parse(const std::string& text) {
  Shard s;
  char slash = 0;
  std::string rest;
  std::istringstream in(text);
  if (!(in >> s.index >> slash >> s.count) || slash != '/' || (in >> rest) || s.count < 1 ||
      s.index < 1 || s.index > s.count)
    throw ConfigError(fmt::format("--shard '{}': expected K/N with 1 <= K <= N", text));
  return s;
}

bool Shard::contains(const std::string& key) const {
  return count <= 1 ||
         static_cast<int>(fnv1a(key) % static_cast<std::uint64_t>(count)) == index - 1;
}

std::uint64_t trial_sample_index(const std::string& dataset, const std::string& frame,
                                 const std::string& range, int trial) {
  return mix_seed(fnv1a(dataset + "|" + frame + "|" + range), 0x7121A1,
                  static_cast<std::uint64_t>(trial));
}

std::uint64_t trial_method_seed(std::uint64_t spec_seed, const std::string& key) {
  return mix_seed(spec_seed, 0x3E7D0D, fnv1a(key));
}

void check_sweep_spec(SweepSpec& spec, const DatasetOpener& opener_in) {
  const DatasetOpener opener = default_opener(opener_in);
  for (auto& d : spec.datasets) {
    if (to_generate(d)) {
      check_dataset_frames(d, generated_frame_count(d.generate));
      continue;
    }
    std::unique_ptr<Dataset> ds;
    try {
      ds = opener(d.path);
    } catch (const DataError&) {
      throw;
    } catch (const std::exception& e) {
      throw DataError(d.path.string(), fmt::format("dataset '{}': {}", d.label, e.what()));
    }
    if (!ds) throw DataError(d.path.string(), fmt::format("dataset '{}' did not open", d.label));
    check_dataset_frames(d, ds->size());
  }
  for (const auto& m : spec.methods) {
    try {
      // The factories reject unknown keys and bad weights (the refiner's as well).
      methods::create_method(m.name, m.config, m.refine, m.refine_config);
    } catch (const ConfigError& e) {
      throw ConfigError(
          fmt::format("{}: method '{}': {}", spec.source.string(), m.label, e.what()));
    } catch (const DataError&) {
      throw;
    } catch (const std::exception& e) {
      throw ConfigError(fmt::format("{}: method '{}' cannot be created: {}", spec.source.string(),
                                    m.label, e.what()));
    }
  }
  if (spec.robustness && spec.robustness->regenerate) {
    if (!generator_available())
      throw ConfigError(fmt::format(
          "{}: robustness mode 'regenerate' needs the render module's generate_sequence; this "
          "build has none",
          spec.source.string()));
    for (const auto& d : spec.datasets)
      if (varies(spec, d) && d.generate.is_null())
        throw ConfigError(fmt::format(
            "{}: dataset '{}' is on a regenerate robustness axis but has no 'generate' block",
            spec.source.string(), d.label));
  }
  if (spec.robustness) {
    bool any = false;
    for (const auto& d : spec.datasets) any = any || varies(spec, d);
    if (!any)
      throw ConfigError(
          fmt::format("{}: the robustness axis applies to no dataset", spec.source.string()));
  }
}

void check_sweep_spec(SweepSpec& spec) {
  check_sweep_spec(spec, DatasetOpener{});
}

}  // namespace calibench::validate
