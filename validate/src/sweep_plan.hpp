#pragma once
// The plan of a sweep (internal to validate): its trials in their fixed order, the datasets
// they read, the varied values of a robustness axis. sweep_plan.cpp builds it and checks a
// spec; sweep.cpp runs it.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "calibench/validate/sweep.hpp"

namespace calibench::validate::detail {

// FNV-1a, 64 bit: a stable string hash (std::hash is not specified across platforms).
inline std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

// One trial to run, by indices into the spec.
struct Trial {
  std::size_t dataset = 0;
  int variant = -1;       // index into robustness values, -1 without an axis
  std::size_t frame = 0;  // index into DatasetSpec::frames
  std::size_t range = 0;
  std::size_t protocol = 0;
  int trial = 0;
  std::size_t method = 0;
  std::string key;
};

/// Whether dataset `d` is on the spec's robustness axis.
bool varies(const SweepSpec& spec, const DatasetSpec& d);
/// The varied parameter and value of `variant` (an index into the axis' values; -1: none).
std::optional<std::string> varied_param(const SweepSpec& spec, int variant);
std::optional<double> varied_value(const SweepSpec& spec, int variant);

/// Every trial of the spec in a fixed order: dataset, varied value, frame, range, protocol,
/// trial, method. The methods of one input sit side by side.
std::vector<Trial> enumerate_trials(const SweepSpec& spec,
                                    const std::vector<std::unique_ptr<Dataset>>& datasets);
/// The spec's datasets, opened and labelled.
std::vector<std::unique_ptr<Dataset>> open_datasets(const SweepSpec& spec,
                                                    const DatasetOpener& opener);
/// `opener`, or calibench::open_dataset when it is empty.
DatasetOpener default_opener(const DatasetOpener& opener);
/// Dataset indices of the n - 1 frames fitted with frame `index` (of `size`): the ones after
/// it, then the ones before it where the dataset ends.
std::vector<std::size_t> joint_frame_indices(std::size_t index, std::size_t size, std::size_t n);

}  // namespace calibench::validate::detail
