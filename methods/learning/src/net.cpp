#include "calibench/learning/net.hpp"

#include <Eigen/Geometry>

#include "calibench/core/error.hpp"

namespace calibench::learning {

torch::Tensor quaternion_multiply(const torch::Tensor& a, const torch::Tensor& b) {
  const auto aw = a.select(1, 0), ax = a.select(1, 1), ay = a.select(1, 2), az = a.select(1, 3);
  const auto bw = b.select(1, 0), bx = b.select(1, 1), by = b.select(1, 2), bz = b.select(1, 3);
  return torch::stack(
      {aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
       aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw},
      1);
}

torch::Tensor quaternion_conjugate(const torch::Tensor& q) {
  return torch::cat({q.narrow(1, 0, 1), -q.narrow(1, 1, 3)}, 1);
}

torch::Tensor quaternion_angle(const torch::Tensor& a, const torch::Tensor& b) {
  // d = a^-1 b; angle = 2 atan2(|vec d|, |w d|). The norm is taken as sqrt(|v|^2 + e) - sqrt(e)
  // so that it is exactly zero, and smooth, at d = identity.
  constexpr double kEps = 1e-12;
  const auto d = quaternion_multiply(quaternion_conjugate(a), b);
  const auto v2 = d.narrow(1, 1, 3).pow(2).sum(1);
  const auto vnorm = torch::sqrt(v2 + kEps) - std::sqrt(kEps);
  return 2.0 * torch::atan2(vnorm, d.select(1, 0).abs());
}

torch::Tensor quaternion_to_matrix(const torch::Tensor& q_in) {
  const auto q = q_in / q_in.norm(2, 1, true).clamp_min(1e-12);
  const auto w = q.select(1, 0), x = q.select(1, 1), y = q.select(1, 2), z = q.select(1, 3);
  const auto r00 = 1 - 2 * (y * y + z * z), r01 = 2 * (x * y - w * z), r02 = 2 * (x * z + w * y);
  const auto r10 = 2 * (x * y + w * z), r11 = 1 - 2 * (x * x + z * z), r12 = 2 * (y * z - w * x);
  const auto r20 = 2 * (x * z - w * y), r21 = 2 * (y * z + w * x), r22 = 1 - 2 * (x * x + y * y);
  return torch::stack({r00, r01, r02, r10, r11, r12, r20, r21, r22}, 1).view({-1, 3, 3});
}

torch::Tensor transform_points(const torch::Tensor& translation, const torch::Tensor& rotation,
                               const torch::Tensor& points) {
  const auto R = quaternion_to_matrix(rotation.view({1, 4}))[0];
  return points.matmul(R.t()) + translation.view({1, 3});
}

torch::Tensor point_distance_loss(const Prediction& prediction, const LossTarget& target) {
  const auto B = static_cast<std::size_t>(prediction.translation.size(0));
  if (target.points.size() != B) {
    throw Error("point_distance_loss: " + std::to_string(target.points.size()) +
                " point sets for a batch of " + std::to_string(B));
  }
  std::vector<torch::Tensor> per_sample;
  per_sample.reserve(B);
  for (std::size_t i = 0; i < B; ++i) {
    const auto& P = target.points[i];
    if (P.size(0) == 0) {
      per_sample.push_back(prediction.translation.sum() * 0.0);
      continue;
    }
    const auto ii = static_cast<std::int64_t>(i);
    const auto moved_pred =
        transform_points(prediction.translation[ii], prediction.rotation[ii], P);
    const auto moved_gt = transform_points(target.translation[ii], target.rotation[ii], P);
    per_sample.push_back((moved_pred - moved_gt).norm(2, 1).mean());
  }
  return torch::stack(per_sample).mean();
}

SE3 correction_to_se3(const torch::Tensor& translation, const torch::Tensor& rotation) {
  const auto t = translation.detach().to(torch::kCPU, torch::kDouble).contiguous();
  const auto q = rotation.detach().to(torch::kCPU, torch::kDouble).contiguous();
  const double* tp = t.data_ptr<double>();
  const double* qp = q.data_ptr<double>();
  Eigen::Quaterniond quat(qp[0], qp[1], qp[2], qp[3]);
  if (!(quat.norm() > 0.0)) throw Error("correction_to_se3: zero or non-finite quaternion");
  quat.normalize();
  SE3 T = SE3::Identity();
  T.linear() = quat.toRotationMatrix();
  T.translation() = Vec3(tp[0], tp[1], tp[2]);
  return T;
}

void se3_to_correction(const SE3& T, torch::Tensor& translation, torch::Tensor& rotation) {
  const Eigen::Quaterniond q = canonical_quaternion(Eigen::Quaterniond(T.rotation()));
  const Vec3 t = T.translation();
  translation = torch::tensor({t.x(), t.y(), t.z()}, torch::kDouble);
  rotation = torch::tensor({q.w(), q.x(), q.y(), q.z()}, torch::kDouble);
}

}  // namespace calibench::learning
