#pragma once
// The visual grid's pictures: a camera image with the LiDAR points projected through a given
// extrinsic and coloured by depth, and the frame loader that finds a trial's frame again from
// the sweep manifest.
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/frame.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::reports {

struct OverlayStyle {
  int width_px = 620;         ///< output width; the image is scaled, the camera with it
  double max_depth_m = 50.0;  ///< depth colour scale (core's log-depth turbo): far end, metres
  double image_dim = 0.8;     ///< the photo is darkened so the points stand out
  int point_radius_px = 0;    ///< 0: single pixels, so misalignment stays visible
};

/// Image of `frame` with its cloud projected by T_cam_lidar (scaled to style.width_px).
cv::Mat draw_projection(const Frame& frame, const SE3& T_cam_lidar, const OverlayStyle& style);

/// The window of `crop` pixels (full-resolution image coordinates) that best shows an
/// extrinsic's alignment: the one holding the most LiDAR depth edges (at T_gt) that land on
/// strong image gradients, such as poles and car edges; where the frame carries a semantic
/// mask (synthetic data), edges on cars, poles, signs and trunks count three times.
cv::Rect find_edge_crop(const Frame& frame, const SE3& T_gt, cv::Size crop);

/// The projection through T_cam_lidar at full resolution, cut to `crop` and enlarged to
/// `width_px` (nearest neighbour, so single points stay visible).
cv::Mat draw_crop(const Frame& frame, const SE3& T_cam_lidar, const cv::Rect& crop, int width_px,
                  const OverlayStyle& style);

/// Loads trial frames by (dataset, frame_index), opening each dataset once. The dataset's
/// folder is found in the manifest's spec (any object whose name/label/id equals the record's
/// dataset and that has a path), else the record's dataset is taken as a path itself
/// (absolute, or relative to the results folder or the working directory).
class FrameLoader {
 public:
  FrameLoader(nlohmann::json manifest, fs::path results_dir);
  /// Throws DataError / Error when the dataset cannot be found or the frame not read.
  const Frame& load(const std::string& dataset, std::size_t frame_index);
  fs::path dataset_path(const std::string& dataset) const;

 private:
  nlohmann::json manifest_;
  fs::path results_dir_;
  std::map<std::string, std::unique_ptr<Dataset>> datasets_;
  std::map<std::pair<std::string, std::size_t>, Frame> frames_;
};

/// 4x4 row-major 16-number JSON array -> transform. Throws Error on a malformed array.
SE3 transform_from_json(const nlohmann::json& a);

}  // namespace calibench::reports
