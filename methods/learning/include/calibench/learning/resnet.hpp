#pragma once
// A ResNet-18-style encoder (basic blocks) whose sub-module names follow torchvision
// (conv1, bn1, layer1..layer4, each block conv1/bn1/conv2/bn2/downsample.{0,1}), so an
// ImageNet state dict loads by name. Width and input channels are parameters, so the same
// code gives the RGB branch, LCCNet's 1-channel LiDAR branch (a biased stem without batch
// norm and LeakyReLU(0.1), then ReLU basic blocks, as in the authors' models/LCCNet.py) and
// CalibNet's half-width depth branch.
#include <vector>

#include <torch/torch.h>

namespace calibench::learning {

struct ResNetOptions {
  int in_channels = 3;
  int base_width = 64;                     ///< channels of conv1 and layer1 (x2 per layer)
  std::vector<int> blocks = {2, 2, 2, 2};  ///< ResNet-18
  double leaky_slope = 0.0;                ///< blocks: 0 is ReLU, else LeakyReLU(slope)
  /// The stem (conv1, bn1 and its activation):
  bool stem_bias = false;          ///< conv1 has a bias
  bool stem_batch_norm = true;     ///< bn1 follows conv1 (without it there is no bn1 module)
  double stem_leaky_slope = -1.0;  ///< < 0: as the blocks; 0: ReLU; else LeakyReLU(slope)
  /// The input is mapped to (x - input_shift) / input_scale first (LCCNet's RGB encoder:
  /// 0.45 and 0.225, on top of the ImageNet normalisation of its input).
  double input_shift = 0.0;
  double input_scale = 1.0;
};

class BasicBlockImpl : public torch::nn::Module {
 public:
  BasicBlockImpl(int in_channels, int out_channels, int stride, double leaky_slope);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
  torch::nn::Sequential downsample{nullptr};

 private:
  double leaky_slope_;
};
TORCH_MODULE(BasicBlock);

class ResNetEncoderImpl : public torch::nn::Module {
 public:
  explicit ResNetEncoderImpl(const ResNetOptions& options);
  /// Features after conv1 (1/2), layer1 (1/4), layer2 (1/8), layer3 (1/16), layer4 (1/32).
  std::vector<torch::Tensor> features(const torch::Tensor& x);
  /// The 1/32 feature map only.
  torch::Tensor forward(const torch::Tensor& x);
  int out_channels() const { return 8 * options_.base_width; }
  torch::nn::Conv2d conv1{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr};  ///< null without stem_batch_norm
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr}, layer4{nullptr};

 private:
  torch::Tensor stem(const torch::Tensor& x);
  ResNetOptions options_;
};
TORCH_MODULE(ResNetEncoder);

}  // namespace calibench::learning
