#include "calibench/learning/resnet.hpp"

#include "calibench/core/error.hpp"

namespace calibench::learning {

namespace nn = torch::nn;

namespace {
nn::Conv2d conv(int in, int out, int k, int stride, int pad, bool bias = false) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(bias));
}
torch::Tensor act(const torch::Tensor& x, double slope) {
  return slope > 0.0 ? torch::leaky_relu(x, slope) : torch::relu(x);
}
}  // namespace

BasicBlockImpl::BasicBlockImpl(int in_channels, int out_channels, int stride, double leaky_slope)
    : leaky_slope_(leaky_slope) {
  conv1 = register_module("conv1", conv(in_channels, out_channels, 3, stride, 1));
  bn1 = register_module("bn1", nn::BatchNorm2d(out_channels));
  conv2 = register_module("conv2", conv(out_channels, out_channels, 3, 1, 1));
  bn2 = register_module("bn2", nn::BatchNorm2d(out_channels));
  if (stride != 1 || in_channels != out_channels) {
    downsample =
        register_module("downsample", nn::Sequential(conv(in_channels, out_channels, 1, stride, 0),
                                                     nn::BatchNorm2d(out_channels)));
  }
}

torch::Tensor BasicBlockImpl::forward(const torch::Tensor& x) {
  auto y = act(bn1(conv1(x)), leaky_slope_);
  y = bn2(conv2(y));
  const auto identity = downsample ? downsample->forward(x) : x;
  return act(y + identity, leaky_slope_);
}

ResNetEncoderImpl::ResNetEncoderImpl(const ResNetOptions& options) : options_(options) {
  if (options.blocks.size() != 4 || options.base_width <= 0 || options.in_channels <= 0) {
    throw ConfigError("ResNetEncoder: expected 4 block counts and positive widths");
  }
  if (!(options.input_scale > 0.0)) throw ConfigError("ResNetEncoder: input_scale must be > 0");
  const int w = options.base_width;
  conv1 = register_module("conv1", conv(options.in_channels, w, 7, 2, 3, options.stem_bias));
  if (options.stem_batch_norm) bn1 = register_module("bn1", nn::BatchNorm2d(w));
  auto make_layer = [&](int in, int out, int blocks, int stride) {
    nn::Sequential layer;
    for (int b = 0; b < blocks; ++b) {
      layer->push_back(
          BasicBlock(b == 0 ? in : out, out, b == 0 ? stride : 1, options.leaky_slope));
    }
    return layer;
  };
  layer1 = register_module("layer1", make_layer(w, w, options.blocks[0], 1));
  layer2 = register_module("layer2", make_layer(w, 2 * w, options.blocks[1], 2));
  layer3 = register_module("layer3", make_layer(2 * w, 4 * w, options.blocks[2], 2));
  layer4 = register_module("layer4", make_layer(4 * w, 8 * w, options.blocks[3], 2));
}

torch::Tensor ResNetEncoderImpl::stem(const torch::Tensor& x_in) {
  const auto& o = options_;
  const torch::Tensor x = (o.input_shift != 0.0 || o.input_scale != 1.0)
                              ? (x_in - o.input_shift) / o.input_scale
                              : x_in;
  auto y = conv1(x);
  if (bn1) y = bn1(y);
  return act(y, o.stem_leaky_slope < 0.0 ? o.leaky_slope : o.stem_leaky_slope);
}

std::vector<torch::Tensor> ResNetEncoderImpl::features(const torch::Tensor& x) {
  std::vector<torch::Tensor> out;
  auto y = stem(x);
  out.push_back(y);
  y = torch::max_pool2d(y, 3, 2, 1);
  y = layer1->forward(y);
  out.push_back(y);
  y = layer2->forward(y);
  out.push_back(y);
  y = layer3->forward(y);
  out.push_back(y);
  y = layer4->forward(y);
  out.push_back(y);
  return out;
}

torch::Tensor ResNetEncoderImpl::forward(const torch::Tensor& x) {
  auto y = stem(x);
  y = torch::max_pool2d(y, 3, 2, 1);
  return layer4->forward(layer3->forward(layer2->forward(layer1->forward(y))));
}

}  // namespace calibench::learning
