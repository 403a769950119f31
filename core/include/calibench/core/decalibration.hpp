#pragma once
// Decalibration sampling: reproducible perturbations of a ground-truth extrinsic.
//
// T_init = T_delta * T_gt. T_delta is expressed in the *camera* frame: it is applied after
// T_gt has taken the points into the camera, so its rotation turns the camera-frame points
// about the camera origin and its translation shifts them in camera axes. This is the
// convention of LCCNet and CalibNet_pytorch, so ranges mean the same thing as in their papers.
#include <cstdint>
#include <string>
#include <vector>

#include "calibench/core/transform.hpp"

namespace calibench {

/// Maximum perturbation. Radians and metres.
struct DecalibRange {
  double max_rotation_rad = 0.0;
  double max_translation_m = 0.0;
  /// "20deg/1.5m", for labels and file names.
  std::string label() const;
  /// Parse "20,1.5" or "20deg/1.5m" (degrees, metres) into a range. Throws on bad input.
  static DecalibRange parse(const std::string& text);
  /// Parse ranges separated by ';' ("20,1.5;10,1.0"); an empty text gives none.
  static std::vector<DecalibRange> parse_list(const std::string& text);
  static DecalibRange from_deg_m(double deg, double m);
};

enum class DecalibProtocol {
  /// (a) Each Euler angle uniform in [-R, R], each translation axis uniform in [-T, T] (LCCNet).
  kUniformPerAxis,
  /// (b) Angle uniform in [0, R], translation norm uniform in [0, T], then uniformly random
  ///     directions on the sphere for both (CalibNet_pytorch). Smaller on average than (a).
  kMagnitudeThenDirection,
  /// (c) Angle exactly R and translation norm exactly T, uniformly random directions.
  kFixedMagnitude,
};

std::string to_string(DecalibProtocol p);
/// Accepts "uniform", "magnitude", "fixed" (and the long names). Throws on anything else.
DecalibProtocol parse_protocol(const std::string& name);

/// Draws T_delta. Sample k of seed s is a pure function of (s, k, range, protocol), so trials
/// can be drawn in any order, on any thread, and sharded runs agree with unsharded ones.
class DecalibrationSampler {
 public:
  DecalibrationSampler(DecalibRange range, DecalibProtocol protocol, std::uint64_t seed);

  SE3 sample(std::uint64_t index) const;
  /// T_init = T_delta(index) * T_gt.
  SE3 perturb(const SE3& T_gt, std::uint64_t index) const { return sample(index) * T_gt; }

  const DecalibRange& range() const { return range_; }
  DecalibProtocol protocol() const { return protocol_; }
  std::uint64_t seed() const { return seed_; }

 private:
  DecalibRange range_;
  DecalibProtocol protocol_;
  std::uint64_t seed_;
};

/// A 64-bit mix of (seed, stream, index), for deriving independent RNG seeds (SplitMix64).
std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index = 0);

}  // namespace calibench
