#pragma once
// Image masks for Calib-Anything and the three places they come from.
//
// A MaskSet stores masks as the public code does: one CV_8UC4 image whose pixel lists up to
// four mask ids (1..255, 0 ends the list), so overlapping SAM masks are kept, plus each mask's
// pixel count. Providers turn a Frame into a MaskSet; none of them reads files when asked for
// masks: SAM masks are read once, by SamMaskLibrary, when the method is configured.
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "calibench/calib_anything/settings.hpp"
#include "calibench/core/frame.hpp"

namespace calibench::calib_anything {

namespace fs = std::filesystem;

struct MaskSet {
  cv::Mat labels;                ///< CV_8UC4: up to four mask ids per pixel, 0 = none
  std::vector<int> pixel_count;  ///< pixels of mask id k + 1
  int width() const { return labels.cols; }
  int height() const { return labels.rows; }
  std::size_t size() const { return pixel_count.size(); }
  bool empty() const { return pixel_count.empty(); }
};

/// From an image of region ids (CV_32S or CV_16U, 0 = no region): each region becomes one
/// mask; the largest max_masks regions are kept (ids ordered by decreasing area).
MaskSet masks_from_regions(const cv::Mat& regions, int max_masks = 255);
/// Appends src's masks to dst as overlapping masks (ids after dst's; at most 255 in all, a
/// pixel keeps up to four).
void add_masks(MaskSet& dst, const MaskSet& src);
/// From binary masks (CV_8U, pixel >= 128 is inside), in order: mask k gets id k + 1. Masks
/// beyond 255 are dropped; a pixel keeps the first four masks that cover it (public code).
MaskSet masks_from_binary(const std::vector<cv::Mat>& masks);

/// The public code's processed_mask.py: every mask covering at least `min_fraction` of the
/// image keeps only its pixels within 30 + H*W / area pixels (chessboard distance) of its
/// boundary, so large regions (road, sky, walls) score their edges, where misalignment shows.
void cut_large_masks_to_edge_band(MaskSet& masks, double min_fraction = 0.02);

/// Built-in segmenter (see SegmenterSettings): CV_32S region ids from 1, every pixel labelled.
cv::Mat segment_image(const cv::Mat& image_bgr, const SegmenterSettings& settings);

class MaskProvider {
 public:
  virtual ~MaskProvider() = default;
  virtual std::string name() const = 0;
  /// Masks of one frame at the frame's image size. Throws calibench::Error with a reason when
  /// the frame has none (no image, no instance mask, no SAM folder for it).
  virtual MaskSet masks(const Frame& frame) const = 0;
};

/// Segment Anything masks read from disk in the layout the public code and SAM's
/// scripts/amg.py use: `<sam_dir>/<frame id>/*.png`, one binary PNG per mask (white inside),
/// read in natural file-name order (0.png, 1.png, ..., 10.png), at most 255 per frame. Other
/// files (metadata.csv) are ignored. Everything is read and packed when the library is built.
class SamMaskLibrary {
 public:
  /// Reads every frame folder under `dir`. Throws DataError naming the folder or file when
  /// the folder is missing, holds no frame folder with masks, or a mask cannot be read.
  static std::shared_ptr<const SamMaskLibrary> load(const fs::path& dir);
  /// Reads one frame folder of PNG masks (also used by load()).
  static MaskSet read_frame_folder(const fs::path& folder);
  bool has(const std::string& frame_id) const { return frames_.count(frame_id) != 0; }
  /// Throws Error when the frame has no masks in the library.
  MaskSet get(const std::string& frame_id) const;
  std::vector<std::string> frame_ids() const;
  const fs::path& dir() const { return dir_; }

 private:
  fs::path dir_;
  std::map<std::string, std::vector<uchar>> frames_;  ///< PNG-encoded packed masks per frame
  std::map<std::string, std::vector<int>> counts_;
};

class SamMasks : public MaskProvider {
 public:
  SamMasks(std::shared_ptr<const SamMaskLibrary> library, bool edge_band)
      : library_(std::move(library)), edge_band_(edge_band) {}
  std::string name() const override { return "sam"; }
  MaskSet masks(const Frame& frame) const override;

 private:
  std::shared_ptr<const SamMaskLibrary> library_;
  bool edge_band_;
};

class BuiltinSegmenterMasks : public MaskProvider {
 public:
  explicit BuiltinSegmenterMasks(SegmenterSettings settings) : settings_(settings) {}
  std::string name() const override { return "builtin"; }
  MaskSet masks(const Frame& frame) const override;

 private:
  SegmenterSettings settings_;
};

/// Renderer instance masks (Frame::instance_mask, synthetic data): the segmentation oracle.
class GroundTruthMasks : public MaskProvider {
 public:
  std::string name() const override { return "gt"; }
  MaskSet masks(const Frame& frame) const override;
};

/// The provider the settings ask for. `masks: sam` reads the SAM folder here, once.
std::shared_ptr<const MaskProvider> make_mask_provider(const CalibAnythingSettings& settings);

}  // namespace calibench::calib_anything
