#pragma once
// The learned methods' shared defaults, each in one named place (issue #25). The trainer, the
// data loader, the architectures' preset lists and the `train` command read them from here;
// defaults that the validator and the CLI must agree on too live in core/defaults.hpp.
#include <array>
#include <cstddef>

#include "calibench/core/defaults.hpp"

namespace calibench::learning {

/// The size presets every learned architecture offers: the paper's network, a half-width one
/// on a 128 x 256 input, a quarter-width CPU-sized one (the reference weights), a test-sized one.
inline constexpr std::array<const char*, 4> kPresetNames = {"paper", "small", "lean", "tiny"};
/// The preset `train` builds when none is named.
inline constexpr const char* kDefaultPreset = "small";

/// Samples per optimisation step; every reference ladder in weights/ was trained with it.
inline constexpr std::size_t kDefaultBatchSize = 8;
/// Data loading threads and the bounded prefetch queue depth, in batches.
inline constexpr int kDefaultLoaderWorkers = 2;
inline constexpr std::size_t kDefaultPrefetchBatches = 4;

}  // namespace calibench::learning
