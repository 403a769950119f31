#include "calibench/learning/preprocess.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/projection.hpp"

namespace calibench::learning {

namespace {

/// Top-left of the pad/crop window in the source image: centred crop when the image is
/// larger than the pad size, otherwise 0 (padding goes to the right and bottom).
int crop_origin(int size, int pad) {
  return size > pad ? (size - pad) / 2 : 0;
}

void check_settings(const PreprocessSettings& s) {
  if (s.input_width <= 0 || s.input_height <= 0 || s.pad_width <= 0 || s.pad_height <= 0) {
    throw ConfigError("preprocess: input and pad sizes must be positive");
  }
}

}  // namespace

CameraModel network_camera(const CameraModel& camera, const PreprocessSettings& settings) {
  check_settings(settings);
  CameraModel out = camera;
  const double sx = static_cast<double>(settings.input_width) / settings.pad_width;
  const double sy = static_cast<double>(settings.input_height) / settings.pad_height;
  const double cx = camera.cx - crop_origin(camera.width, settings.pad_width);
  const double cy = camera.cy - crop_origin(camera.height, settings.pad_height);
  // Pixel centres at integer coordinates: u' = (u + 0.5) s - 0.5 (cv::resize's mapping).
  out.fx = camera.fx * sx;
  out.fy = camera.fy * sy;
  out.cx = (cx + 0.5) * sx - 0.5;
  out.cy = (cy + 0.5) * sy - 0.5;
  out.width = settings.input_width;
  out.height = settings.input_height;
  return out;
}

namespace {

/// torchvision ColorJitter semantics on RGB float in [0, 1], in a fixed order: brightness,
/// contrast, saturation.
void color_jitter(cv::Mat& f, const ColorJitterSettings& j, Rng& rng) {
  const double b = rng.uniform(1.0 - j.brightness, 1.0 + j.brightness);
  const double c = rng.uniform(1.0 - j.contrast, 1.0 + j.contrast);
  const double sat = rng.uniform(1.0 - j.saturation, 1.0 + j.saturation);
  f *= b;
  cv::min(f, 1.0, f);
  cv::Mat gray;
  cv::cvtColor(f, gray, cv::COLOR_RGB2GRAY);
  const double mean_gray = cv::mean(gray)[0];
  f = (f - cv::Scalar::all(mean_gray)) * c + cv::Scalar::all(mean_gray);
  cv::min(cv::max(f, 0.0), 1.0, f);
  cv::cvtColor(f, gray, cv::COLOR_RGB2GRAY);
  cv::Mat gray3;
  cv::cvtColor(gray, gray3, cv::COLOR_GRAY2RGB);
  f = (f - gray3) * sat + gray3;
  cv::min(cv::max(f, 0.0), 1.0, f);
}

/// Crop (centred) where larger than the pad size, then pad with zeros at the right and bottom.
cv::Mat crop_or_pad(const cv::Mat& image, const PreprocessSettings& s) {
  const int x0 = crop_origin(image.cols, s.pad_width);
  const int y0 = crop_origin(image.rows, s.pad_height);
  const int w = std::min(image.cols, s.pad_width);
  const int h = std::min(image.rows, s.pad_height);
  cv::Mat padded;
  cv::copyMakeBorder(image(cv::Rect(x0, y0, w, h)), padded, 0, s.pad_height - h, 0, s.pad_width - w,
                     cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return padded;
}

/// A [channels, height, width] tensor that owns its memory (a permuted view may already count
/// as contiguous when channels == 1, so contiguous() alone could return a view of `f`).
torch::Tensor to_chw(const cv::Mat& f, int width, int height, int channels) {
  cv::Mat c = f.isContinuous() ? f : f.clone();
  auto t = torch::from_blob(c.data, {height, width, channels}, torch::kFloat);
  return t.permute({2, 0, 1}).clone(at::MemoryFormat::Contiguous);
}

}  // namespace

torch::Tensor prepare_rgb(const cv::Mat& image_bgr, const PreprocessSettings& s, Rng* jitter) {
  check_settings(s);
  if (image_bgr.empty() || image_bgr.type() != CV_8UC3) {
    throw Error("prepare_rgb: expected a non-empty 8-bit BGR image");
  }
  const cv::Scalar mean(s.mean[0], s.mean[1], s.mean[2]), std(s.std[0], s.std[1], s.std[2]);
  const cv::Size size(s.input_width, s.input_height);
  cv::Mat rgb, f;
  if (s.resize == ResizeMode::kOfficialLCCNet) {
    // ToTensor, Normalize, F.pad with zeros, F.interpolate(bilinear).
    cv::cvtColor(image_bgr, rgb, cv::COLOR_BGR2RGB);
    rgb.convertTo(f, CV_32FC3, 1.0 / 255.0);
    if (jitter != nullptr) color_jitter(f, s.jitter, *jitter);
    f = (f - mean) / std;
    cv::Mat resized;
    cv::resize(crop_or_pad(f, s), resized, size, 0, 0, cv::INTER_LINEAR);
    return to_chw(resized, s.input_width, s.input_height, 3);
  }
  cv::Mat resized;
  const bool shrinking = s.input_width < s.pad_width && s.input_height < s.pad_height;
  cv::resize(crop_or_pad(image_bgr, s), resized, size, 0, 0,
             shrinking ? cv::INTER_AREA : cv::INTER_LINEAR);
  cv::cvtColor(resized, rgb, cv::COLOR_BGR2RGB);
  rgb.convertTo(f, CV_32FC3, 1.0 / 255.0);
  if (jitter != nullptr) color_jitter(f, s.jitter, *jitter);
  f = (f - mean) / std;
  return to_chw(f, s.input_width, s.input_height, 3);
}

bool kept_by_planar_filter(const LidarPoint& p, const PreprocessSettings& s) {
  const float d = static_cast<float>(s.min_planar_distance_m);
  return !(std::abs(p.x) < d && std::abs(p.y) < d);
}

std::vector<std::size_t> kept_points(const PointCloud& cloud, const PreprocessSettings& s) {
  std::vector<std::size_t> keep;
  keep.reserve(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (kept_by_planar_filter(cloud.points[i], s)) keep.push_back(i);
  }
  return keep;
}

namespace {

/// ResizeMode::kOfficialLCCNet: full-resolution sparse depth, last point wins, then padded and
/// resized bilinearly.
torch::Tensor official_lidar(const PointCloud& cloud, const CameraModel& camera,
                             const SE3& T_cam_lidar, const PreprocessSettings& s,
                             std::size_t* n_pixels) {
  ProjectionSettings ps;
  ps.min_depth_m = s.min_depth_m;
  ps.max_depth_m = s.max_depth_m;
  const Projection projection = project_points(cloud, camera, T_cam_lidar, ps);
  const int x0 = crop_origin(camera.width, s.pad_width);
  const int y0 = crop_origin(camera.height, s.pad_height);
  cv::Mat depth(s.pad_height, s.pad_width, CV_32F, cv::Scalar(0.0f));
  const float scale = static_cast<float>(1.0 / s.depth_scale_m);
  for (std::size_t k = 0; k < projection.uv.size(); ++k) {  // in scan order
    if (!kept_by_planar_filter(cloud.points[projection.index[k]], s)) continue;
    const float u = projection.uv[k].x(), v = projection.uv[k].y();
    if (!(u > 0.0f && v > 0.0f && u < static_cast<float>(camera.width) &&
          v < static_cast<float>(camera.height))) {
      continue;
    }
    const int x = static_cast<int>(std::floor(u)) - x0, y = static_cast<int>(std::floor(v)) - y0;
    if (x < 0 || y < 0 || x >= s.pad_width || y >= s.pad_height) continue;
    depth.at<float>(y, x) = s.depth_encoding == DepthEncoding::kInverseDepth
                                ? 1.0f / projection.depth[k]
                                : projection.depth[k] * scale;
  }
  if (n_pixels != nullptr) *n_pixels = static_cast<std::size_t>(cv::countNonZero(depth));
  cv::Mat resized;
  cv::resize(depth, resized, cv::Size(s.input_width, s.input_height), 0, 0, cv::INTER_LINEAR);
  return to_chw(resized, s.input_width, s.input_height, 1);
}

}  // namespace

torch::Tensor prepare_lidar(const PointCloud& cloud, const CameraModel& camera,
                            const SE3& T_cam_lidar, const PreprocessSettings& s,
                            std::size_t* n_pixels) {
  check_settings(s);
  if (s.resize == ResizeMode::kOfficialLCCNet) {
    return official_lidar(cloud, camera, T_cam_lidar, s, n_pixels);
  }
  const CameraModel net_cam = network_camera(camera, s);
  ProjectionSettings ps;
  ps.min_depth_m = s.min_depth_m;
  ps.max_depth_m = s.max_depth_m;
  Projection projection = project_points(cloud, net_cam, T_cam_lidar, ps);
  // LCCNet drops points within min_planar_distance_m of the sensor in both x and y.
  std::size_t kept = 0;
  for (std::size_t k = 0; k < projection.uv.size(); ++k) {
    if (!kept_by_planar_filter(cloud.points[projection.index[k]], s)) continue;
    projection.uv[kept] = projection.uv[k];
    projection.depth[kept] = projection.depth[k];
    projection.index[kept] = projection.index[k];
    ++kept;
  }
  projection.uv.resize(kept);
  projection.depth.resize(kept);
  projection.index.resize(kept);
  const SparseImages images = rasterize(projection, cloud, s.input_width, s.input_height);
  if (n_pixels != nullptr) *n_pixels = images.n_pixels;
  cv::Mat encoded;
  if (s.depth_encoding == DepthEncoding::kInverseDepth) {
    encoded = images.inverse_depth.clone();
  } else {
    encoded = images.depth * (1.0 / s.depth_scale_m);
  }
  if (!encoded.isContinuous()) encoded = encoded.clone();
  return torch::from_blob(encoded.data, {1, s.input_height, s.input_width}, torch::kFloat).clone();
}

NetworkInput prepare_input(const Frame& frame, const SE3& T_init, const PreprocessSettings& s) {
  NetworkInput in;
  in.camera = network_camera(frame.camera, s);
  in.rgb = prepare_rgb(frame.image, s);
  in.lidar = prepare_lidar(frame.cloud, frame.camera, T_init, s, &in.n_lidar_pixels);
  return in;
}

}  // namespace calibench::learning
