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
    for (;;) {
      const auto hz = static_cast<std::int32_t>(static_cast<std::uint32_t>(rng.next() >> 32));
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
    }
  }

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
  }

  std::int64_t k_[128];
  double w_[128];
  double f_[128];
};

}  // namespace calibench::raycast::detail
