#pragma once
// Differentiable Lie-group maps on LibTorch tensors, batched. They mirror core's
// calibench::so3_exp / se3_exp / make_transform (core/transform.hpp) so a network's output
// means exactly what the rest of calibench means by it.
#include <torch/torch.h>

namespace calibench::calibnet {

/// Rodrigues: rotation vectors [B, 3] (axis * angle, rad) -> rotation matrices [B, 3, 3].
/// A second-order Taylor series is used near zero so values and gradients stay finite.
torch::Tensor so3_exp(const torch::Tensor& phi);

/// Rotation vector [B, 3] and translation [B, 3] -> homogeneous transforms [B, 4, 4]
/// (no Jacobian coupling, as core's make_transform). CalibNet's two heads map through this.
torch::Tensor make_transform(const torch::Tensor& phi, const torch::Tensor& t);

/// Rotations [B, 3, 3] and translations [B, 3] -> homogeneous transforms [B, 4, 4].
torch::Tensor assemble_transform(const torch::Tensor& R, const torch::Tensor& t);

/// Exponential map of twists [B, 6] ordered (rho, phi), as core's se3_exp.
torch::Tensor se3_exp(const torch::Tensor& xi);

}  // namespace calibench::calibnet
