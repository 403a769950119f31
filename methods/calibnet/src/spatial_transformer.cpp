#include "calibench/calibnet/spatial_transformer.hpp"

namespace calibench::calibnet {

torch::Tensor back_project(const torch::Tensor& depth_hw, const torch::Tensor& K,
                           const torch::Tensor& offset) {
  TORCH_CHECK(depth_hw.dim() == 2, "back_project expects a depth map [H, W]");
  const auto nonzero = (depth_hw > 0).nonzero();  // [N, 2] (v, u)
  const auto v = nonzero.select(1, 0).to(depth_hw.scalar_type());
  const auto u = nonzero.select(1, 1).to(depth_hw.scalar_type());
  const auto z = depth_hw.index({nonzero.select(1, 0), nonzero.select(1, 1)});
  const auto fx = K[0][0], fy = K[1][1], cx = K[0][2], cy = K[1][2];
  const auto x = (u - cx) / fx * z;
  const auto y = (v - cy) / fy * z;
  // The map holds X + b; points are returned in the camera-0 frame.
  return torch::stack({x, y, z}, 1) - offset.view({1, 3});
}

torch::Tensor transform_points(const torch::Tensor& T, const torch::Tensor& points) {
  const auto R = T.narrow(0, 0, 3).narrow(1, 0, 3);
  const auto t = T.narrow(0, 0, 3).select(1, 3);
  return points.matmul(R.transpose(0, 1)) + t.view({1, 3});
}

torch::Tensor splat_depth(const torch::Tensor& points, const torch::Tensor& K,
                          const torch::Tensor& offset, int height, int width,
                          const SpatialTransformerSettings& settings) {
  const auto options = points.options();
  const auto n_pixels = static_cast<std::int64_t>(height) * width;
  auto numerator = torch::zeros({n_pixels}, options);
  auto weight_sum = torch::zeros({n_pixels}, options);
  const auto p = points + offset.view({1, 3});
  const auto in_front = p.select(1, 2) > settings.min_depth_m;
  const auto q = p.index({in_front});
  if (q.size(0) > 0) {
    const auto z = q.select(1, 2);
    const auto u = K[0][0] * q.select(1, 0) / z + K[0][2];
    const auto v = K[1][1] * q.select(1, 1) / z + K[1][2];
    // The corner indices are constants; the weights carry the gradient.
    const auto u0 = u.detach().floor();
    const auto v0 = v.detach().floor();
    const auto fu = u - u0;
    const auto fv = v - v0;
    const auto u0i = u0.to(torch::kLong);
    const auto v0i = v0.to(torch::kLong);
    for (int du = 0; du <= 1; ++du) {
      for (int dv = 0; dv <= 1; ++dv) {
        const auto w = (du ? fu : 1 - fu) * (dv ? fv : 1 - fv);
        const auto ui = u0i + du;
        const auto vi = v0i + dv;
        const auto inside = (ui >= 0) & (ui < width) & (vi >= 0) & (vi < height);
        const auto index = (vi * width + ui).index({inside});
        const auto wi = w.index({inside});
        numerator = numerator.index_add(0, index, wi * z.index({inside}));
        weight_sum = weight_sum.index_add(0, index, wi);
      }
    }
  }
  return (numerator / weight_sum.clamp_min(1.0)).view({height, width});
}

torch::Tensor transform_depth_map(const torch::Tensor& depth, const TensorCamera& camera,
                                  const torch::Tensor& T,
                                  const SpatialTransformerSettings& settings) {
  TORCH_CHECK(depth.dim() == 4 && depth.size(1) == 1, "depth must be [B, 1, H, W]");
  const auto B = depth.size(0);
  const int H = static_cast<int>(depth.size(2));
  const int W = static_cast<int>(depth.size(3));
  std::vector<torch::Tensor> out;
  out.reserve(static_cast<std::size_t>(B));
  for (std::int64_t b = 0; b < B; ++b) {
    const auto K = camera.K[b];
    const auto offset = camera.offset[b];
    const auto points = back_project(depth[b][0], K, offset);
    out.push_back(splat_depth(transform_points(T[b], points), K, offset, H, W, settings));
  }
  return torch::stack(out, 0).unsqueeze(1);
}

}  // namespace calibench::calibnet
