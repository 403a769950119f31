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

cv::Rect find_edge_crop(const Frame& frame, const SE3& T_gt, cv::Size crop) {
  if (frame.image.empty()) throw Error("frame " + frame.id + " has no image");
  const int W = frame.image.cols, H = frame.image.rows;
  crop.width = std::min(crop.width, W);
  crop.height = std::min(crop.height, H);
  CameraModel camera = frame.camera;
  camera.width = W;
  camera.height = H;
  const SparseImages sparse = project_to_images(frame.cloud, camera, T_gt);
  cv::Mat grey, gx, gy, magnitude;
  cv::cvtColor(frame.image, grey, cv::COLOR_BGR2GRAY);
  cv::Sobel(grey, gx, CV_32F, 1, 0, 3);
  cv::Sobel(grey, gy, CV_32F, 0, 1, 3);
  cv::magnitude(gx, gy, magnitude);
  const bool semantic = !frame.semantic_mask.empty() && frame.semantic_mask.cols == W &&
                        frame.semantic_mask.rows == H;
  // hits(v, u): a depth edge on an image edge; a depth edge is a point with a neighbour
  // within 3 px that lies over 1 m (and 10%) deeper or nearer.
  cv::Mat hits(H, W, CV_32F, cv::Scalar(0));
  constexpr int kR = 3;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const float z = sparse.depth.at<float>(v, u);
      if (z <= 0) continue;
      bool edge = false;
      for (int dv = -kR; dv <= kR && !edge; ++dv)
        for (int du = -kR; du <= kR && !edge; ++du) {
          const int vv = v + dv, uu = u + du;
          if (vv < 0 || uu < 0 || vv >= H || uu >= W) continue;
          const float z2 = sparse.depth.at<float>(vv, uu);
          edge = z2 > 0 && std::abs(z2 - z) > std::max(1.0f, 0.1f * z);
        }
      if (!edge || magnitude.at<float>(v, u) < 80.0f) continue;
      float w = 1.0f;
      if (semantic) {
        const int c = frame.semantic_mask.at<std::uint16_t>(v, u);
        if (c == 10 || c == 71 || c == 80 || c == 81) w = 3.0f;  // car, trunk, pole, sign
      }
      hits.at<float>(v, u) = w;
    }
  cv::Mat sum;
  cv::integral(hits, sum, CV_64F);
  cv::Rect best(std::max(0, (W - crop.width) / 2), std::max(0, (H - crop.height) / 2), crop.width,
                crop.height);
  double best_score = -1;
  for (int y = 0; y + crop.height <= H; y += 8)
    for (int x = 0; x + crop.width <= W; x += 8) {
      const double score = sum.at<double>(y + crop.height, x + crop.width) -
                           sum.at<double>(y, x + crop.width) - sum.at<double>(y + crop.height, x) +
                           sum.at<double>(y, x);
      if (score > best_score) {
        best_score = score;
        best = cv::Rect(x, y, crop.width, crop.height);
      }
    }
  return best;
}

cv::Mat draw_crop(const Frame& frame, const SE3& T_cam_lidar, const cv::Rect& crop, int width_px,
                  const OverlayStyle& style) {
  OverlayStyle full = style;
  full.width_px = frame.image.cols;
  const cv::Mat image = draw_projection(frame, T_cam_lidar, full);
  const cv::Rect r = crop & cv::Rect(0, 0, image.cols, image.rows);
  if (r.area() == 0) throw Error("frame " + frame.id + ": the crop lies outside the image");
  cv::Mat out;
  const double s = static_cast<double>(width_px) / r.width;
  cv::resize(image(r), out, cv::Size(), s, s, cv::INTER_NEAREST);
  return out;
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
  options.ground_truth_extras = true;  // the semantic mask guides the zoomed crop
  return frames_.emplace(key, ds->load(frame_index, options)).first->second;
}

}  // namespace calibench::reports
