#include "calibench/calib_anything/masks.hpp"

#include <algorithm>
#include <cctype>
#include <numeric>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/lsc.hpp>
#include <opencv2/ximgproc/seeds.hpp>
#include <opencv2/ximgproc/segmentation.hpp>
#include <opencv2/ximgproc/slic.hpp>

#include "calibench/core/error.hpp"

namespace calibench::calib_anything {
namespace {

constexpr int kMaxMasks = 255;
constexpr int kMaxMasksPerPixel = 4;

// Adds mask `id` to a pixel's list of up to four ids (the public code's LoadMaskFile rule).
void add_id(cv::Vec4b& pixel, int id) {
  for (int c = 0; c < kMaxMasksPerPixel; ++c) {
    if (pixel[c] == 0) {
      pixel[c] = static_cast<uchar>(id);
      return;
    }
  }
}

// Natural order: names whose stems are numbers sort numerically, before other names.
bool natural_less(const fs::path& a, const fs::path& b) {
  const std::string sa = a.stem().string(), sb = b.stem().string();
  auto numeric = [](const std::string& s) {
    return !s.empty() &&
           std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
  };
  const bool na = numeric(sa), nb = numeric(sb);
  if (na && nb) {
    if (sa.size() != sb.size()) return sa.size() < sb.size();
    return sa < sb;
  }
  if (na != nb) return na;
  return a.filename().string() < b.filename().string();
}

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
};

}  // namespace

MaskSet masks_from_regions(const cv::Mat& regions, int max_masks) {
  if (regions.empty() || (regions.type() != CV_32S && regions.type() != CV_16U)) {
    throw Error("calib-anything: region image must be a non-empty CV_32S or CV_16U image");
  }
  cv::Mat ids;
  regions.convertTo(ids, CV_32S);
  std::map<int, int> area;
  for (int v = 0; v < ids.rows; ++v) {
    const int* row = ids.ptr<int>(v);
    for (int u = 0; u < ids.cols; ++u)
      if (row[u] > 0) ++area[row[u]];
  }
  std::vector<std::pair<int, int>> by_area(area.begin(), area.end());  // (region, pixels)
  std::stable_sort(by_area.begin(), by_area.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  const int keep = std::min<int>({static_cast<int>(by_area.size()), max_masks, kMaxMasks});
  std::map<int, int> mask_of;
  MaskSet out;
  for (int k = 0; k < keep; ++k) {
    mask_of[by_area[k].first] = k + 1;
    out.pixel_count.push_back(by_area[k].second);
  }
  out.labels = cv::Mat::zeros(ids.size(), CV_8UC4);
  for (int v = 0; v < ids.rows; ++v) {
    const int* row = ids.ptr<int>(v);
    cv::Vec4b* dst = out.labels.ptr<cv::Vec4b>(v);
    for (int u = 0; u < ids.cols; ++u) {
      if (row[u] <= 0) continue;
      const auto it = mask_of.find(row[u]);
      if (it != mask_of.end()) dst[u][0] = static_cast<uchar>(it->second);
    }
  }
  return out;
}

MaskSet masks_from_binary(const std::vector<cv::Mat>& masks) {
  MaskSet out;
  if (masks.empty()) return out;
  const cv::Size size = masks.front().size();
  out.labels = cv::Mat::zeros(size, CV_8UC4);
  const int n = std::min<int>(static_cast<int>(masks.size()), kMaxMasks);
  for (int k = 0; k < n; ++k) {
    const cv::Mat& m = masks[k];
    if (m.size() != size || m.type() != CV_8U) {
      throw Error(fmt::format("calib-anything: mask {} is {}x{} type {}, expected {}x{} CV_8U", k,
                              m.cols, m.rows, m.type(), size.width, size.height));
    }
    int white = 0;
    for (int v = 0; v < size.height; ++v) {
      const uchar* src = m.ptr<uchar>(v);
      cv::Vec4b* dst = out.labels.ptr<cv::Vec4b>(v);
      for (int u = 0; u < size.width; ++u) {
        if (src[u] >= 128) {
          ++white;
          add_id(dst[u], k + 1);
        }
      }
    }
    out.pixel_count.push_back(white);
  }
  return out;
}

void cut_large_masks_to_edge_band(MaskSet& masks, double min_fraction) {
  const double area = static_cast<double>(masks.labels.total());
  for (std::size_t k = 0; k < masks.size(); ++k) {
    const int n_white = masks.pixel_count[k];
    if (n_white <= 0 || n_white < min_fraction * area) continue;
    const int id = static_cast<int>(k) + 1;
    cv::Mat inside(masks.labels.size(), CV_8U, cv::Scalar(0));
    for (int v = 0; v < inside.rows; ++v) {
      const cv::Vec4b* src = masks.labels.ptr<cv::Vec4b>(v);
      uchar* dst = inside.ptr<uchar>(v);
      for (int u = 0; u < inside.cols; ++u)
        for (int c = 0; c < 4; ++c)
          if (src[u][c] == id) dst[u] = 255;
    }
    // Chessboard distance to the nearest pixel outside the mask; the image border is not an
    // edge (as np.gradient in processed_mask.py).
    cv::Mat distance;
    cv::distanceTransform(inside, distance, cv::DIST_C, 3, CV_32F);
    const float margin = static_cast<float>(30.0 + area / n_white);
    int kept = 0;
    for (int v = 0; v < inside.rows; ++v) {
      cv::Vec4b* px = masks.labels.ptr<cv::Vec4b>(v);
      const float* d = distance.ptr<float>(v);
      for (int u = 0; u < inside.cols; ++u) {
        for (int c = 0; c < 4; ++c) {
          if (px[u][c] != id) continue;
          if (d[u] <= margin) {
            ++kept;
          } else {  // drop this id from the pixel's list, keeping the list packed
            for (int c2 = c; c2 < 3; ++c2) px[u][c2] = px[u][c2 + 1];
            px[u][3] = 0;
          }
          break;
        }
      }
    }
    masks.pixel_count[k] = kept;
  }
}

cv::Mat segment_image(const cv::Mat& image_bgr, const SegmenterSettings& s) {
  if (image_bgr.empty() || image_bgr.type() != CV_8UC3) {
    throw Error("calib-anything: the built-in segmenter needs an 8-bit BGR image");
  }
  cv::Mat regions;  // CV_32S, ids from 0
  switch (s.algorithm) {
    case SegmenterAlgorithm::kGraph: {
      auto graph = cv::ximgproc::segmentation::createGraphSegmentation(
          s.sigma, static_cast<float>(s.k), s.min_size);
      graph->processImage(image_bgr, regions);
      break;
    }
    case SegmenterAlgorithm::kSlic: {
      cv::Mat lab_in;
      cv::cvtColor(image_bgr, lab_in, cv::COLOR_BGR2Lab);
      auto slic = cv::ximgproc::createSuperpixelSLIC(lab_in, cv::ximgproc::SLICO, s.region_size);
      slic->iterate(10);
      slic->enforceLabelConnectivity(25);
      slic->getLabels(regions);
      break;
    }
    case SegmenterAlgorithm::kSeeds: {
      const int count = std::max(
          16, static_cast<int>(image_bgr.total() / (static_cast<double>(s.region_size) * s.region_size)));
      auto seeds = cv::ximgproc::createSuperpixelSEEDS(image_bgr.cols, image_bgr.rows, 3, count, 4);
      seeds->iterate(image_bgr, 4);
      seeds->getLabels(regions);
      break;
    }
    case SegmenterAlgorithm::kLsc: {
      auto lsc = cv::ximgproc::createSuperpixelLSC(image_bgr, s.region_size);
      lsc->iterate(10);
      lsc->enforceLabelConnectivity(25);
      lsc->getLabels(regions);
      break;
    }
  }
  double max_id = 0.0;
  cv::minMaxLoc(regions, nullptr, &max_id);
  const int n = static_cast<int>(max_id) + 1;

  // Region statistics in Lab (perceptual distances) and 4-neighbour adjacency.
  cv::Mat lab;
  cv::cvtColor(image_bgr, lab, cv::COLOR_BGR2Lab);
  std::vector<cv::Vec3d> sum(n, cv::Vec3d(0, 0, 0));
  std::vector<int> area(n, 0);
  std::map<std::pair<int, int>, int> border;  // (a < b) -> shared border length
  for (int v = 0; v < regions.rows; ++v) {
    const int* row = regions.ptr<int>(v);
    const int* below = v + 1 < regions.rows ? regions.ptr<int>(v + 1) : nullptr;
    const cv::Vec3b* c = lab.ptr<cv::Vec3b>(v);
    for (int u = 0; u < regions.cols; ++u) {
      const int a = row[u];
      sum[a] += cv::Vec3d(c[u][0], c[u][1], c[u][2]);
      ++area[a];
      if (u + 1 < regions.cols && row[u + 1] != a)
        ++border[{std::min(a, row[u + 1]), std::max(a, row[u + 1])}];
      if (below != nullptr && below[u] != a)
        ++border[{std::min(a, below[u]), std::max(a, below[u])}];
    }
  }
  UnionFind uf(n);
  std::vector<cv::Vec3d> mean_sum = sum;
  std::vector<int> merged_area = area;
  auto distance = [&](int a, int b) {
    const cv::Vec3d ma = mean_sum[a] / std::max(1, merged_area[a]);
    const cv::Vec3d mb = mean_sum[b] / std::max(1, merged_area[b]);
    return cv::norm(ma - mb);
  };
  auto merge = [&](int a, int b) {
    a = uf.find(a);
    b = uf.find(b);
    if (a == b) return;
    uf.parent[b] = a;
    mean_sum[a] += mean_sum[b];
    merged_area[a] += merged_area[b];
  };
  // 1) Merge neighbours of similar colour, most similar first (greedy region merging, as in
  //    hierarchical segmentation), so one object's shading bands become one region.
  std::vector<std::pair<double, std::pair<int, int>>> edges;
  for (const auto& [ab, len] : border)
    if (len >= 8) edges.push_back({distance(ab.first, ab.second), ab});
  std::sort(edges.begin(), edges.end());
  for (const auto& [d0, ab] : edges) {
    const int a = uf.find(ab.first), b = uf.find(ab.second);
    if (a != b && distance(a, b) < s.merge_color_distance) merge(a, b);
  }
  // 2) Regions below the minimum area join the neighbour of closest colour.
  const int min_area = static_cast<int>(s.min_area_fraction * static_cast<double>(regions.total()));
  for (int pass = 0; pass < 3; ++pass) {
    std::vector<std::pair<double, int>> best(n, {1e300, -1});
    for (const auto& [ab, len] : border) {
      const int a = uf.find(ab.first), b = uf.find(ab.second);
      if (a == b) continue;
      const double d = distance(a, b);
      if (merged_area[a] < min_area && d < best[a].first) best[a] = {d, b};
      if (merged_area[b] < min_area && d < best[b].first) best[b] = {d, a};
    }
    bool any = false;
    for (int r = 0; r < n; ++r) {
      if (uf.find(r) == r && best[r].second >= 0 && merged_area[r] < min_area) {
        merge(best[r].second, r);
        any = true;
      }
    }
    if (!any) break;
  }
  cv::Mat out(regions.size(), CV_32S);
  for (int v = 0; v < regions.rows; ++v) {
    const int* src = regions.ptr<int>(v);
    int* dst = out.ptr<int>(v);
    for (int u = 0; u < regions.cols; ++u) dst[u] = uf.find(src[u]) + 1;
  }
  return out;
}

MaskSet SamMaskLibrary::read_frame_folder(const fs::path& folder) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (ext == ".png") files.push_back(entry.path());
  }
  if (ec) throw DataError(folder.string(), "cannot list the SAM mask folder: " + ec.message());
  if (files.empty()) throw DataError(folder.string(), "no PNG masks in the SAM mask folder");
  std::sort(files.begin(), files.end(), natural_less);
  if (files.size() > static_cast<std::size_t>(kMaxMasks)) files.resize(kMaxMasks);
  std::vector<cv::Mat> masks;
  for (const fs::path& f : files) {
    cv::Mat m = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
    if (m.empty()) throw DataError(f.string(), "cannot read the mask image");
    if (!masks.empty() && m.size() != masks.front().size()) {
      throw DataError(f.string(), fmt::format("mask is {}x{} but the first mask is {}x{}", m.cols,
                                              m.rows, masks.front().cols, masks.front().rows));
    }
    masks.push_back(std::move(m));
  }
  return masks_from_binary(masks);
}

std::shared_ptr<const SamMaskLibrary> SamMaskLibrary::load(const fs::path& dir) {
  if (!fs::is_directory(dir)) {
    throw DataError(dir.string(),
                    "SAM mask folder does not exist (expected <sam_dir>/<frame id>/"
                    "*.png as written by segment-anything's scripts/amg.py)");
  }
  auto lib = std::make_shared<SamMaskLibrary>();
  lib->dir_ = dir;
  std::vector<fs::path> subdirs;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.is_directory()) subdirs.push_back(entry.path());
  std::sort(subdirs.begin(), subdirs.end());
  for (const fs::path& sub : subdirs) {
    bool has_png = false;
    for (const auto& e : fs::directory_iterator(sub))
      if (e.path().extension() == ".png" || e.path().extension() == ".PNG") has_png = true;
    if (!has_png) continue;
    const MaskSet set = read_frame_folder(sub);
    std::vector<uchar> png;
    if (!cv::imencode(".png", set.labels, png)) {
      throw DataError(sub.string(), "cannot pack the masks");
    }
    lib->frames_[sub.filename().string()] = std::move(png);
    lib->counts_[sub.filename().string()] = set.pixel_count;
  }
  if (lib->frames_.empty()) {
    throw DataError(dir.string(),
                    "no frame folder with PNG masks (expected <sam_dir>/<frame "
                    "id>/*.png)");
  }
  return lib;
}

MaskSet SamMaskLibrary::get(const std::string& frame_id) const {
  const auto it = frames_.find(frame_id);
  if (it == frames_.end()) {
    throw Error(fmt::format("no SAM masks for frame '{}' under {}", frame_id, dir_.string()));
  }
  MaskSet set;
  set.labels = cv::imdecode(it->second, cv::IMREAD_UNCHANGED);
  set.pixel_count = counts_.at(frame_id);
  return set;
}

std::vector<std::string> SamMaskLibrary::frame_ids() const {
  std::vector<std::string> ids;
  for (const auto& [id, png] : frames_) ids.push_back(id);
  return ids;
}

MaskSet SamMasks::masks(const Frame& frame) const {
  MaskSet set = library_->get(frame.id);
  if (edge_band_) cut_large_masks_to_edge_band(set);
  if (set.width() != frame.camera.width || set.height() != frame.camera.height) {
    throw Error(fmt::format("SAM masks of frame '{}' are {}x{} but the camera is {}x{}", frame.id,
                            set.width(), set.height(), frame.camera.width, frame.camera.height));
  }
  return set;
}

void add_masks(MaskSet& dst, const MaskSet& src) {
  if (dst.labels.empty()) {
    dst = src;
    return;
  }
  const int offset = static_cast<int>(dst.size());
  const int n = std::min<int>(static_cast<int>(src.size()), kMaxMasks - offset);
  if (n <= 0) return;
  for (int v = 0; v < dst.labels.rows; ++v) {
    cv::Vec4b* d = dst.labels.ptr<cv::Vec4b>(v);
    const cv::Vec4b* s = src.labels.ptr<cv::Vec4b>(v);
    for (int u = 0; u < dst.labels.cols; ++u)
      for (int c = 0; c < kMaxMasksPerPixel && s[u][c] != 0; ++c)
        if (s[u][c] <= n) add_id(d[u], s[u][c] + offset);
  }
  for (int k = 0; k < n; ++k) dst.pixel_count.push_back(src.pixel_count[k]);
}

MaskSet BuiltinSegmenterMasks::masks(const Frame& frame) const {
  if (frame.image.empty()) throw Error("frame has no image to segment");
  MaskSet set = masks_from_regions(segment_image(frame.image, settings_), settings_.max_masks);
  for (double k : settings_.hierarchy_k) {
    SegmenterSettings level = settings_;
    level.algorithm = SegmenterAlgorithm::kGraph;
    level.k = k;
    add_masks(set, masks_from_regions(segment_image(frame.image, level), settings_.max_masks));
  }
  if (settings_.edge_band) cut_large_masks_to_edge_band(set);
  return set;
}

MaskSet GroundTruthMasks::masks(const Frame& frame) const {
  if (frame.instance_mask.empty()) {
    throw Error("frame has no instance mask (ground-truth masks need synthetic data)");
  }
  return masks_from_regions(frame.instance_mask);
}

std::shared_ptr<const MaskProvider> make_mask_provider(const CalibAnythingSettings& settings) {
  switch (settings.masks) {
    case MaskSource::kSam:
      return std::make_shared<SamMasks>(SamMaskLibrary::load(settings.sam_dir),
                                        settings.sam_edge_band);
    case MaskSource::kGroundTruth:
      return std::make_shared<GroundTruthMasks>();
    case MaskSource::kBuiltin:
      break;
  }
  return std::make_shared<BuiltinSegmenterMasks>(settings.segmenter);
}

}  // namespace calibench::calib_anything
