#include "overlays.hpp"

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/overlay.hpp"
#include "calibench/core/projection.hpp"

namespace calibench::reports {

using nlohmann::json;

SE3 transform_from_json(const json& a) {
  if (!a.is_array() || a.size() != 16) {
    throw Error("a transform must be 16 numbers (row-major 4x4), got " + a.dump().substr(0, 80));
  }
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = a[static_cast<std::size_t>(4 * r + c)].get<double>();
  SE3 T = SE3::Identity();
  T.linear() = M.topLeftCorner<3, 3>();
  T.translation() = M.topRightCorner<3, 1>();
  return T;
}

cv::Mat draw_projection(const Frame& frame, const SE3& T_cam_lidar, const OverlayStyle& style) {
  if (frame.image.empty()) throw Error("frame " + frame.id + " has no image");
  // Scale image and camera together, then let core draw the depth-coloured points, so cells
  // stay small and the points crisp.
  const double s = static_cast<double>(style.width_px) / frame.image.cols;
  cv::Mat small;
  cv::resize(frame.image, small, cv::Size(), s, s, cv::INTER_AREA);
  small.convertTo(small, -1, style.image_dim, 0.0);
  CameraModel camera = frame.camera;
  camera.width = frame.image.cols;
  camera.height = frame.image.rows;
  camera = camera.scaled(s);
  OverlaySettings settings;
  settings.point_radius_px = style.point_radius_px;
  settings.far_m = style.max_depth_m;
  return calibench::draw_projection(
      small, project_points(frame.cloud, camera, T_cam_lidar, settings.projection), settings);
}

FrameLoader::FrameLoader(json manifest, fs::path results_dir)
    : manifest_(std::move(manifest)), results_dir_(std::move(results_dir)) {}

namespace {

// Depth-first search of the spec for {name|label|id: dataset, path: ...}.
void find_paths(const json& node, const std::string& dataset, std::vector<std::string>& out) {
  if (node.is_object()) {
    if (node.contains("path") && node["path"].is_string()) {
      for (const char* key : {"name", "label", "id", "dataset"}) {
        if (node.contains(key) && node[key].is_string() &&
            node[key].get<std::string>() == dataset) {
          out.push_back(node["path"].get<std::string>());
        }
      }
      if (fs::path(node["path"].get<std::string>()).filename().string() == dataset) {
        out.push_back(node["path"].get<std::string>());
      }
    }
    for (const auto& kv : node.items()) find_paths(kv.value(), dataset, out);
  } else if (node.is_array()) {
    for (const json& v : node) find_paths(v, dataset, out);
  } else if (node.is_string()) {
    const std::string s = node.get<std::string>();
    if (s != dataset && fs::path(s).filename().string() == dataset) out.push_back(s);
  }
}

}  // namespace

fs::path FrameLoader::dataset_path(const std::string& dataset) const {
  std::vector<std::string> candidates;
  if (manifest_.is_object() && manifest_.contains("spec"))
    find_paths(manifest_["spec"], dataset, candidates);
  candidates.push_back(dataset);
  for (const std::string& c : candidates) {
    const fs::path p(c);
    if (p.is_absolute() && fs::exists(p)) return p;
    if (fs::exists(results_dir_ / p)) return results_dir_ / p;
    if (fs::exists(p)) return fs::absolute(p);
  }
  throw DataError((results_dir_ / "manifest.json").string(),
                  fmt::format("cannot find the folder of dataset '{}' (looked in the spec and "
                              "for a path of that name)",
                              dataset));
}

const Frame& FrameLoader::load(const std::string& dataset, std::size_t frame_index) {
  const auto key = std::make_pair(dataset, frame_index);
  auto it = frames_.find(key);
  if (it != frames_.end()) return it->second;
  auto& ds = datasets_[dataset];
  if (!ds) ds = open_dataset(dataset_path(dataset));
  if (frame_index >= ds->size()) {
    throw DataError(ds->root().string(), fmt::format("frame index {} out of range ({} frames)",
                                                     frame_index, ds->size()));
  }
  LoadOptions options;
  options.ground_truth_extras = false;
  return frames_.emplace(key, ds->load(frame_index, options)).first->second;
}

}  // namespace calibench::reports
