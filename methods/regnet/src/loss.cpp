#include "calibench/regnet/loss.hpp"

namespace calibench::regnet {

RegNetLoss regnet_loss(const torch::Tensor& t_pred, const torch::Tensor& q_pred,
                       const torch::Tensor& t_true, const torch::Tensor& q_true,
                       const LossSettings& settings) {
  RegNetLoss loss;
  loss.translation = 0.5 * (t_pred - t_true).pow(2).sum(1).mean();
  const auto d_plus = (q_pred - q_true).pow(2).sum(1);
  const auto d_minus = (q_pred + q_true).pow(2).sum(1);
  loss.rotation = 0.5 * torch::minimum(d_plus, d_minus).mean();
  loss.total =
      settings.translation_weight * loss.translation + settings.rotation_weight * loss.rotation;
  return loss;
}

}  // namespace calibench::regnet
