#pragma once
// A set of generated sequences, as `calibench generate --sequences M` writes it: sequence i in
// OUT/NN (i zero-padded to two digits at least, as KITTI numbers its sequences) with seed
// first_seed + i. Shard K of N generates the sequences with i mod N = K - 1, so N jobs
// together write exactly the files one unsharded run writes.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace calibench::render {

namespace fs = std::filesystem;

struct SetSequence {
  std::size_t index = 0;  ///< i, 0-based
  std::string name;       ///< "00", "01", ...
  fs::path dir;           ///< out / name
  std::uint64_t seed = 0;
};

/// The sequences of shard `shard_index` of `shard_count` (1-based) of a set of `count`.
/// Throws ConfigError for count 0 or a shard outside 1..shard_count.
std::vector<SetSequence> sequence_set(const fs::path& out, std::size_t count,
                                      std::uint64_t first_seed, int shard_index = 1,
                                      int shard_count = 1);

}  // namespace calibench::render
