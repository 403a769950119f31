// Part of the LiDAR simulator: the keys of a sweep's counter-based random draws. A packet of
// laser l starting at firing f0 draws from mix_seed(seed, l, f0) (core/random.hpp), computed in
// two steps so that a sweep hashes the seed once per laser, not once per packet. The tests
// check both steps against mix_seed (tests/raycast).
#pragma once
#include <cstdint>

#include "calibench/core/random.hpp"

namespace calibench::raycast {

/// The key of laser `l`'s stream: mix_seed(seed, l, f0) = packet_key(laser_key(seed, l), f0).
constexpr std::uint64_t laser_key(std::uint64_t seed, std::uint64_t l) {
  return splitmix64(splitmix64(seed) ^ (l * kSplitMix64Increment));
}

/// The key of the packet of a laser whose stream key is `key`, starting at firing `f0`.
constexpr std::uint64_t packet_key(std::uint64_t key, std::uint64_t f0) {
  return splitmix64(key ^ f0);
}

}  // namespace calibench::raycast
