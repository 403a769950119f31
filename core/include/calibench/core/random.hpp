#pragma once
// A small, platform-independent RNG. std::uniform_real_distribution differs between standard
// libraries, so calibench draws its own numbers to keep seeded results identical everywhere.
#include <algorithm>
#include <cmath>
#include <cstdint>

#include <Eigen/Core>

namespace calibench {

/// SplitMix64's increment and multipliers, for the vectorised copies of splitmix64 (the
/// renderer's and the LiDAR simulator's), which must give its bits.
inline constexpr std::uint64_t kSplitMix64Increment = 0x9E3779B97F4A7C15ULL;
inline constexpr std::uint64_t kSplitMix64Mul1 = 0xBF58476D1CE4E5B9ULL;
inline constexpr std::uint64_t kSplitMix64Mul2 = 0x94D049BB133111EBULL;

constexpr std::uint64_t splitmix64(std::uint64_t x) {
  x += kSplitMix64Increment;
  x = (x ^ (x >> 30)) * kSplitMix64Mul1;
  x = (x ^ (x >> 27)) * kSplitMix64Mul2;
  return x ^ (x >> 31);
}

/// xoshiro256** seeded through SplitMix64.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) {
    std::uint64_t x = seed;
    for (auto& s : s_) {
      x = splitmix64(x);
      s = x;
    }
  }
  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n).
  std::uint64_t below(std::uint64_t n) { return n == 0 ? 0 : next() % n; }
  /// Standard normal (Box-Muller; one value per call, for simplicity and determinism).
  double normal() {
    double u1 = uniform();
    while (u1 <= 0.0) u1 = uniform();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  double normal(double mean, double sigma) { return mean + sigma * normal(); }
  /// Uniformly distributed direction on the unit sphere.
  Eigen::Vector3d unit_vector() {
    const double z = uniform(-1.0, 1.0);
    const double phi = uniform(0.0, 2.0 * M_PI);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
  }

 private:
  static constexpr std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
};

}  // namespace calibench
