#pragma once
// Standard normal deviates by Marsaglia and Tsang's ziggurat ("The Ziggurat Method for
// Generating Random Variables", J. Stat. Software 5(8), 2000), 128 layers, drawing its bits
// from calibench::Rng. Box-Muller costs a log, a sqrt and a cos per value; the ziggurat needs one
// table lookup and one compare 98.8% of the time, which matters at 130k rays per sweep.
#include <cmath>
#include <cstdint>

#include "calibench/core/random.hpp"

namespace calibench::raycast::detail {

class Ziggurat {
 public:
  static const Ziggurat& instance() {
    static const Ziggurat z;
    return z;
  }

  double operator()(Rng& rng) const {
    return sample(static_cast<std::uint32_t>(rng.next() >> 32), rng);
  }

  /// The same with the first candidate's 32 bits given (from a counter-based hash, say);
  /// further draws, if that candidate is not accepted, come from `rng`.
  double sample(std::uint32_t first_bits, Rng& rng) const {
    std::uint32_t bits = first_bits;
    for (;;) {
      const auto hz = static_cast<std::int32_t>(bits);
      const std::uint32_t iz = static_cast<std::uint32_t>(hz) & 127u;
      const std::int64_t mag = hz < 0 ? -static_cast<std::int64_t>(hz) : hz;
      const double x = hz * w_[iz];
      if (mag < k_[iz]) return x;  // inside the layer's rectangle
      if (iz == 0) {
        // The tail beyond r (Marsaglia's method).
        double tx, ty;
        do {
          tx = -std::log(uniform_pos(rng)) / kR;
          ty = -std::log(uniform_pos(rng));
        } while (ty + ty < tx * tx);
        return hz > 0 ? kR + tx : -kR - tx;
      }
      // The wedge between the rectangle and the density.
      if (f_[iz] + rng.uniform() * (f_[iz - 1] - f_[iz]) < std::exp(-0.5 * x * x)) return x;
      bits = static_cast<std::uint32_t>(rng.next() >> 32);  // rejected: a new candidate
    }
  }

  /// The rectangle test in 32 bits: candidate bits b (hz = b as int32) are accepted at once
  /// when |hz| < k32()[b & 127] (|hz| as uint32), with the value hz * w()[b & 127].
  const std::uint32_t* k32() const { return k32_; }
  const double* w() const { return w_; }

 private:
  static constexpr double kR = 3.442619855899;       // start of the tail
  static constexpr double kV = 9.91256303526217e-3;  // area of each layer

  static double uniform_pos(Rng& rng) {
    double u = rng.uniform();
    while (u <= 0.0) u = rng.uniform();
    return u;
  }

  Ziggurat() {
    const double m = 2147483648.0;  // 2^31
    double d = kR, t = kR;
    const double q = kV / std::exp(-0.5 * d * d);
    k_[0] = static_cast<std::int64_t>((d / q) * m);
    k_[1] = 0;
    w_[0] = q / m;
    w_[127] = d / m;
    f_[0] = 1.0;
    f_[127] = std::exp(-0.5 * d * d);
    for (int i = 126; i >= 1; --i) {
      d = std::sqrt(-2.0 * std::log(kV / d + std::exp(-0.5 * d * d)));
      k_[i + 1] = static_cast<std::int64_t>((d / t) * m);
      t = d;
      f_[i] = std::exp(-0.5 * d * d);
      w_[i] = d / m;
    }
    for (int i = 0; i < 128; ++i) k32_[i] = static_cast<std::uint32_t>(k_[i]);
  }

  std::int64_t k_[128];
  double w_[128];
  double f_[128];
  std::uint32_t k32_[128];  // k_ (< 2^31) in 32 bits
};

}  // namespace calibench::raycast::detail
