#pragma once
// Datasets: a lazily read list of frames, opened from a directory whose KITTI layout
// (odometry, raw or object) is detected automatically. Synthetic sequences written by
// `calibench generate` are odometry sequences and open the same way.
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "calibench/core/frame.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/progress.hpp"

namespace calibench {

namespace fs = std::filesystem;

enum class DatasetLayout { kOdometry, kRaw, kObject };
std::string to_string(DatasetLayout layout);

struct DatasetWarning {
  std::string file;
  std::string message;
};

/// What to load with each frame. Skipping the image makes LiDAR-only passes cheap.
struct LoadOptions {
  bool image = true;
  bool ground_truth_extras = true;  ///< depth / normals / masks side folders when present
};

class Dataset {
 public:
  virtual ~Dataset() = default;
  virtual DatasetLayout layout() const = 0;
  virtual const fs::path& root() const = 0;
  /// Number of frames; known without reading any scan or image.
  virtual std::size_t size() const = 0;
  /// Frame id as on disk ("000001").
  virtual std::string frame_id(std::size_t index) const = 0;
  /// Read one frame. Throws DataError on bad input (naming the file).
  virtual Frame load(std::size_t index, const LoadOptions& options = {}) const = 0;
  /// Non-fatal problems noticed while loading (e.g. image size disagrees with calibration).
  virtual std::vector<DatasetWarning> warnings() const = 0;
  /// False for a LiDAR-only sequence (velodyne/, calib.txt, times.txt and no image_2/ images,
  /// as `calibench generate-lidar` and KITTI's velodyne-only download give): its frames have an
  /// empty image and the camera of calib.txt at the size that calib.txt states (S_rect_02), else
  /// at the size that centres P2's principal point (KITTI's P2 then gives about 1219x345
  /// instead of 1242x375).
  virtual bool has_images() const { return true; }
  /// A human-readable label, by default the directory name.
  std::string label;
};

/// Open a directory: an odometry `sequences/NN` folder (or a folder with calib.txt and
/// velodyne/), a raw drive (`YYYY_MM_DD/..._sync` or the day folder), or an object split
/// (`training`/`testing`, or the folder that holds them). Throws DataError naming the path
/// and the layouts tried when nothing matches.
std::unique_ptr<Dataset> open_dataset(const fs::path& path);

struct DatasetSummarySettings {
  /// Frames read, evenly spaced from the first to the last; 0 reads every frame.
  std::size_t max_frames = 20;
  /// Decode each image (which checks it is readable); off, sizes come from the file headers.
  bool read_images = true;
};

/// What `calibench inspect` prints for one frame.
struct FrameSummary {
  std::size_t index = 0;
  std::string id;
  std::size_t n_points = 0;
  std::size_t n_in_image = 0;  ///< points projecting into image_2 with the ground truth
  double fraction_in_image = 0.0;
  int width = 0, height = 0;  ///< image size (the camera's, for a LiDAR-only dataset)
  double timestamp = 0.0;
  bool has_labels = false;        ///< velodyne_labels present
  bool has_ground_truth = false;  ///< depth_2 (simulator) present
  std::string error;              ///< the DataError's message when the frame failed to load
};

struct DatasetSummary {
  DatasetLayout layout = DatasetLayout::kOdometry;
  fs::path root;
  std::string label;
  std::size_t n_frames = 0;          ///< frames in the dataset
  bool has_images = true;            ///< false for a LiDAR-only sequence
  std::vector<FrameSummary> frames;  ///< the frames read
  std::size_t n_failed = 0;          ///< frames read that failed to load
  double mean_points = 0.0;          ///< over the frames that loaded
  double mean_fraction_in_image = 0.0;
  std::vector<DatasetWarning> warnings;
};

/// Reads up to settings.max_frames frames and summarises them. A frame that fails to load is
/// recorded (FrameSummary::error), not thrown, so one bad file does not hide the rest.
DatasetSummary summarize_dataset(const Dataset& dataset,
                                 const DatasetSummarySettings& settings = {},
                                 const ProgressCallback& progress = {});

/// Writes an odometry-layout sequence: image_2/, velodyne/, calib.txt, times.txt, poses.
/// Every file is written atomically.
class OdometryWriter {
 public:
  OdometryWriter(fs::path sequence_dir, kitti::Calibration calib);
  /// Write frame `index` (image and scan). The id is the zero-padded index (6 digits).
  /// A cloud with any optional channel (label, instance, range_true, time) also gets
  /// velodyne_labels/NNNNNN.bin. An empty image is skipped.
  void write_frame(std::size_t index, const cv::Mat& image_bgr, const PointCloud& cloud) const;
  /// Write the simulator's ground truth of frame `index` from the non-empty fields of `frame`:
  /// depth_2/NNNNNN.exr, normals_2/NNNNNN.exr, instance_2/ and semantic_2/NNNNNN.png (16-bit).
  void write_ground_truth(std::size_t index, const Frame& frame) const;
  /// Write calib.txt, times.txt and poses.txt (pass empty poses to skip).
  void write_metadata(const std::vector<double>& times, const std::vector<SE3>& poses) const;
  const fs::path& dir() const { return dir_; }
  static std::string frame_name(std::size_t index);

 private:
  fs::path dir_;
  kitti::Calibration calib_;
};

}  // namespace calibench
