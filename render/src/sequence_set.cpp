#include "calibench/render/sequence_set.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "calibench/core/error.hpp"

namespace calibench::render {

std::vector<SetSequence> sequence_set(const fs::path& out, std::size_t count,
                                      std::uint64_t first_seed, int shard_index, int shard_count) {
  if (count == 0) throw ConfigError("--sequences 0: expected at least one sequence");
  if (shard_count < 1 || shard_index < 1 || shard_index > shard_count)
    throw ConfigError(
        fmt::format("--shard {}/{}: expected K/N with 1 <= K <= N", shard_index, shard_count));
  const int width = std::max<int>(2, static_cast<int>(fmt::format("{}", count - 1).size()));
  std::vector<SetSequence> set;
  for (std::size_t i = static_cast<std::size_t>(shard_index - 1); i < count;
       i += static_cast<std::size_t>(shard_count)) {
    SetSequence s;
    s.index = i;
    s.name = fmt::format("{:0{}}", i, width);
    s.dir = out / s.name;
    s.seed = first_seed + i;
    set.push_back(std::move(s));
  }
  return set;
}

}  // namespace calibench::render
