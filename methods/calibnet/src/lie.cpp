#include "calibench/calibnet/lie.hpp"

namespace calibench::calibnet {
namespace {

// Below this squared angle the closed forms lose precision; their Taylor series take over.
constexpr double kSmallAngleSquared = 1e-8;

/// [B, 3] -> skew matrices [B, 3, 3] such that skew(v) w = v x w.
torch::Tensor skew(const torch::Tensor& v) {
  const auto x = v.select(1, 0), y = v.select(1, 1), z = v.select(1, 2);
  const auto o = torch::zeros_like(x);
  return torch::stack({o, -z, y, z, o, -x, -y, x, o}, 1).view({-1, 3, 3});
}

struct RodriguesCoefficients {
  torch::Tensor a, b, c;  ///< sin(t)/t, (1-cos t)/t^2, (t-sin t)/t^3, each [B, 1, 1]
};

RodriguesCoefficients coefficients(const torch::Tensor& phi) {
  const auto theta2 = (phi * phi).sum(1);
  const auto small = theta2 < kSmallAngleSquared;
  // Evaluate the closed forms on a safe angle so the unused branch never makes NaN gradients.
  const auto safe2 = torch::where(small, torch::ones_like(theta2), theta2);
  const auto theta = safe2.sqrt();
  const auto a_exact = theta.sin() / theta;
  const auto b_exact = (1 - theta.cos()) / safe2;
  const auto c_exact = (theta - theta.sin()) / (safe2 * theta);
  const auto a_taylor = 1 - theta2 / 6;
  const auto b_taylor = 0.5 - theta2 / 24;
  const auto c_taylor = 1.0 / 6.0 - theta2 / 120;
  auto shape = [](const torch::Tensor& s) { return s.view({-1, 1, 1}); };
  return {shape(torch::where(small, a_taylor, a_exact)),
          shape(torch::where(small, b_taylor, b_exact)),
          shape(torch::where(small, c_taylor, c_exact))};
}

torch::Tensor eye_like(const torch::Tensor& phi) {
  return torch::eye(3, phi.options()).unsqueeze(0).expand({phi.size(0), 3, 3});
}

}  // namespace

torch::Tensor assemble_transform(const torch::Tensor& R, const torch::Tensor& t) {
  const auto B = R.size(0);
  auto top = torch::cat({R, t.view({B, 3, 1})}, 2);
  auto bottom = torch::zeros({B, 1, 4}, R.options());
  bottom.select(2, 3).fill_(1.0);
  return torch::cat({top, bottom}, 1);
}

torch::Tensor so3_exp(const torch::Tensor& phi) {
  TORCH_CHECK(phi.dim() == 2 && phi.size(1) == 3, "so3_exp expects [B, 3] rotation vectors");
  const auto K = skew(phi);
  const auto c = coefficients(phi);
  return eye_like(phi) + c.a * K + c.b * K.bmm(K);
}

torch::Tensor make_transform(const torch::Tensor& phi, const torch::Tensor& t) {
  TORCH_CHECK(t.dim() == 2 && t.size(1) == 3, "make_transform expects [B, 3] translations");
  return assemble_transform(so3_exp(phi), t);
}

torch::Tensor se3_exp(const torch::Tensor& xi) {
  TORCH_CHECK(xi.dim() == 2 && xi.size(1) == 6, "se3_exp expects [B, 6] twists (rho, phi)");
  const auto rho = xi.narrow(1, 0, 3);
  const auto phi = xi.narrow(1, 3, 3);
  const auto K = skew(phi);
  const auto c = coefficients(phi);
  const auto KK = K.bmm(K);
  const auto R = eye_like(phi) + c.a * K + c.b * KK;
  const auto V = eye_like(phi) + c.b * K + c.c * KK;  // SO(3) left Jacobian
  return assemble_transform(R, V.bmm(rho.unsqueeze(2)).squeeze(2));
}

}  // namespace calibench::calibnet
