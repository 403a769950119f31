#pragma once
// From a Frame and T_init to network input tensors, as in LCCNet: the image is padded (or
// cropped) to pad_height x pad_width (384 x 1280), then resized to the network input
// (256 x 512); the scan, with points within 3 m in both x and y removed, is projected with
// T_init straight into that resized camera through a z-buffer (nearest point wins each pixel)
// and divided by 80 m. Projecting into the resized camera, rather than resizing a sparse
// full-size depth image, keeps every pixel an actual point depth.
#include <cstddef>
#include <cstdint>

#include <torch/torch.h>
#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/frame.hpp"
#include "calibench/core/random.hpp"

namespace calibench::learning {

enum class DepthEncoding {
  kDepthOverScale,  ///< z / depth_scale_m (LCCNet)
  kInverseDepth,    ///< 1 / z (RegNet)
};

/// How the image and the scan reach the network resolution.
enum class ResizeMode {
  /// calibench's default: the padded image is resized (area), and the scan is projected
  /// straight into the resized camera through a z-buffer.
  kProjectIntoNetworkCamera,
  /// The LCCNet public code (evaluate_calib.py), for its published weights: the image is
  /// ImageNet-normalised, then padded with zeros; the scan is projected at full resolution
  /// (pixel floor(u), floor(v); 0 < u < width and 0 < v < height; the last point in scan order
  /// wins a pixel, no z-buffer) and padded; both are resized bilinearly (half-pixel centres,
  /// no antialiasing, as F.interpolate(mode="bilinear")).
  kOfficialLCCNet,
};

/// Colour jitter factors, each drawn uniformly in [1 - a, 1 + a] (torchvision ColorJitter).
struct ColorJitterSettings {
  double brightness = 0.1;
  double contrast = 0.1;
  double saturation = 0.1;
};

struct PreprocessSettings {
  int input_width = 512;   ///< network input, pixels
  int input_height = 256;  ///< network input, pixels
  int pad_width = 1280;    ///< image padded at the right (or centre-cropped) to this first
  int pad_height = 384;    ///< image padded at the bottom (or centre-cropped) to this first
  ResizeMode resize = ResizeMode::kProjectIntoNetworkCamera;
  DepthEncoding depth_encoding = DepthEncoding::kDepthOverScale;
  double depth_scale_m = 80.0;         ///< divisor for kDepthOverScale
  double min_planar_distance_m = 3.0;  ///< drop points with |x| and |y| both below this
  double min_depth_m = 0.1;            ///< projection near plane
  double max_depth_m = 80.0;           ///< projection far plane
  /// ImageNet mean and std on RGB in [0, 1].
  double mean[3] = {0.485, 0.456, 0.406};
  double std[3] = {0.229, 0.224, 0.225};
  ColorJitterSettings jitter;
};

/// The camera as seen at the network input resolution (crop/pad, then resize).
CameraModel network_camera(const CameraModel& camera, const PreprocessSettings& settings);

/// Image -> [3, H, W] float tensor: crop/pad, resize, optional colour jitter (when `jitter`
/// is given), normalisation. Input is 8-bit BGR.
torch::Tensor prepare_rgb(const cv::Mat& image_bgr, const PreprocessSettings& settings,
                          Rng* jitter = nullptr);

/// Scan -> [1, H, W] float tensor of encoded depth, projected with T_cam_lidar into
/// network_camera(camera). `n_pixels` (optional) receives the number of filled pixels.
torch::Tensor prepare_lidar(const PointCloud& cloud, const CameraModel& camera,
                            const SE3& T_cam_lidar, const PreprocessSettings& settings,
                            std::size_t* n_pixels = nullptr);

/// Both inputs for one frame (no augmentation), for inference.
struct NetworkInput {
  torch::Tensor rgb;    ///< [3, H, W]
  torch::Tensor lidar;  ///< [1, H, W]
  CameraModel camera;   ///< network_camera(frame.camera)
  std::size_t n_lidar_pixels = 0;
};
NetworkInput prepare_input(const Frame& frame, const SE3& T_init,
                           const PreprocessSettings& settings);

/// LCCNet's filter: a point is dropped when both |x| and |y| are below min_planar_distance_m.
bool kept_by_planar_filter(const LidarPoint& p, const PreprocessSettings& settings);

/// Indices of the points kept by the planar-distance filter.
std::vector<std::size_t> kept_points(const PointCloud& cloud, const PreprocessSettings& settings);

}  // namespace calibench::learning
