#pragma once
// RegNet's weighted Euclidean loss (Schneider et al. 2017, Sec. III-C): a Euclidean loss on
// each part of the predicted decalibration, weighted,
//   L = w_t * 1/(2B) sum |t_pred - t_true|^2 + w_q * 1/(2B) sum min(|q_pred - q_true|^2,
//                                                                   |q_pred + q_true|^2),
// (Caffe's EuclideanLoss form, which the paper used). The min over the sign makes q and -q,
// the same rotation, equally good.
#include <torch/torch.h>

namespace calibench::regnet {

struct LossSettings {
  double translation_weight = 1.0;  ///< per metre^2
  double rotation_weight = 1.0;     ///< per unit quaternion distance^2 (about (angle/2)^2)
};

struct RegNetLoss {
  torch::Tensor total, translation, rotation;
};

/// t [B, 3] metres, q [B, 4] unit (w, x, y, z).
RegNetLoss regnet_loss(const torch::Tensor& t_pred, const torch::Tensor& q_pred,
                       const torch::Tensor& t_true, const torch::Tensor& q_true,
                       const LossSettings& settings = {});

}  // namespace calibench::regnet
