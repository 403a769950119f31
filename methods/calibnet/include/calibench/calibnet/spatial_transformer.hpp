#pragma once
// CalibNet's 3D spatial transformer (Iyer et al. 2018, Sec. III-C): back-project a sparse
// depth map with K, move the points by a rigid transform, and re-project them into a depth
// map, differentiably in the transform.
//
// Splatting: each re-projected point spreads its depth over the four pixels around its
// sub-pixel position with bilinear weights w. A pixel's depth is sum(w z) / max(sum(w), 1).
// This is continuous in the point positions (the weights are, and max(., 1) is), so the
// output is differentiable in T almost everywhere, and pixels covered by several points get
// their weighted mean while a partly covered pixel fades smoothly to empty. A point that lands
// exactly on a pixel centre gives that pixel exactly its depth, so the identity transform
// reproduces the input. We chose this over a soft z-buffer: it needs no temperature, and at
// the small corrections CalibNet predicts, occlusion changes are rare (the original used a
// nearest-pixel scatter, which has zero gradient with respect to the pixel position).
//
// Camera: a pinhole K in the network's image and KITTI's baseline offset b (core/camera.hpp):
// the depth map holds z of X_cam + b, and T acts in the camera-0 frame, so a pixel's point
// X + b becomes T (X) + b.
#include <vector>

#include <torch/torch.h>

namespace calibench::calibnet {

/// Pinhole intrinsics of the network input, batched: K [B, 3, 3], offset b [B, 3] (metres).
struct TensorCamera {
  torch::Tensor K;
  torch::Tensor offset;
};

struct SpatialTransformerSettings {
  double min_depth_m = 0.1;  ///< re-projected points closer than this along z are dropped
};

/// The back-projected points of one depth map: camera-0 frame points [N, 3] (X, without b).
/// Pixels with depth <= 0 are empty and give no point.
torch::Tensor back_project(const torch::Tensor& depth_hw, const torch::Tensor& K,
                           const torch::Tensor& offset);

/// Points [N, 3] in the camera-0 frame -> depth map [H, W] of the camera (K, offset),
/// by the bilinear splat described above.
torch::Tensor splat_depth(const torch::Tensor& points, const torch::Tensor& K,
                          const torch::Tensor& offset, int height, int width,
                          const SpatialTransformerSettings& settings = {});

/// Apply a rigid transform [4, 4] to points [N, 3].
torch::Tensor transform_points(const torch::Tensor& T, const torch::Tensor& points);

/// The whole transformer, batched: depth [B, 1, H, W] (metres, 0 = empty), T [B, 4, 4]
/// -> depth [B, 1, H, W].
torch::Tensor transform_depth_map(const torch::Tensor& depth, const TensorCamera& camera,
                                  const torch::Tensor& T,
                                  const SpatialTransformerSettings& settings = {});

}  // namespace calibench::calibnet
