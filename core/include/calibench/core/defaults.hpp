#pragma once
// Defaults that several modules share, each in one named place (DEVELOPERS.md). A default of
// one module is the in-class initialiser of its Settings struct; these are the ones that
// modules which do not depend on each other (the learned methods, the validator, the CLI) must
// agree on.
#include <vector>

#include "calibench/core/decalibration.hpp"

namespace calibench {

/// The decalibration protocol a command or spec uses when none is named: uniform per axis,
/// LCCNet's (and the seed study's) protocol.
inline constexpr DecalibProtocol kDefaultProtocol = DecalibProtocol::kUniformPerAxis;

/// LCCNet's five training ranges, widest first (Lv et al. 2021): the learned methods' default
/// ladder (learning::default_ladder_ranges) and the sweep specs' `lccnet-ladder`.
inline std::vector<DecalibRange> lccnet_ladder_ranges() {
  return {DecalibRange::from_deg_m(20, 1.5), DecalibRange::from_deg_m(10, 1.0),
          DecalibRange::from_deg_m(5, 0.5), DecalibRange::from_deg_m(2, 0.2),
          DecalibRange::from_deg_m(1, 0.1)};
}

}  // namespace calibench
