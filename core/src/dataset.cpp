// The three KITTI layouts as lazily read datasets, and layout detection.
#include "calibench/core/dataset.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"

namespace calibench {

std::string to_string(DatasetLayout layout) {
  switch (layout) {
    case DatasetLayout::kOdometry:
      return "odometry";
    case DatasetLayout::kRaw:
      return "raw";
    case DatasetLayout::kObject:
      return "object";
  }
  return "unknown";
}

namespace {

/// Where one frame's files are. Nothing is read until load().
struct FrameFiles {
  std::string id;
  std::string stem;  ///< file name without extension ("000001")
  fs::path scan;
  fs::path image;
  fs::path calib;      ///< object layout: per-frame calibration file
  fs::path side_root;  ///< odometry layout: folder holding the ground-truth side folders
  double timestamp = 0.0;
  std::optional<Vec3> velocity_cam;  ///< odometry layout with poses.txt (Frame::velocity_cam)
};

/// Sorted stems of the files with `extension` in `dir`.
std::vector<std::string> list_stems(const fs::path& dir, const std::string& extension) {
  std::vector<std::string> stems;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    if (entry.path().extension() != extension) continue;
    const std::string stem = entry.path().stem().string();
    if (!stem.empty() && stem[0] == '.') continue;  // temporary files of atomic writes
    stems.push_back(stem);
  }
  std::sort(stems.begin(), stems.end());
  return stems;
}

bool is_dir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}
bool is_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

/// "2011-09-26 13:02:25.964389445" -> seconds since midnight.
double parse_raw_timestamp(const fs::path& file, int line, const std::string& text) {
  int year = 0, month = 0, day = 0, hour = 0, minute = 0;
  double second = 0.0;
  if (std::sscanf(text.c_str(), "%d-%d-%d %d:%d:%lf", &year, &month, &day, &hour, &minute,
                  &second) != 6)
    throw DataError(file.string(), line, "timestamp",
                    fmt::format("expected 'YYYY-MM-DD HH:MM:SS.fffffffff', got '{}'", text));
  return hour * 3600.0 + minute * 60.0 + second;
}

std::vector<double> read_raw_timestamps(const fs::path& path) {
  std::vector<double> times;
  std::istringstream in(read_file(path));
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    times.push_back(parse_raw_timestamp(path, line_no, line));
  }
  return times;
}

std::string default_label(const fs::path& dir) {
  const std::string name = dir.filename().string();
  const bool generic =
      name == "training" || name == "testing" ||
      std::all_of(name.begin(), name.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
  if (generic && !dir.parent_path().filename().empty())
    return dir.parent_path().filename().string() + "/" + name;
  return name;
}

/// Behaviour shared by the three layouts: the frame list, image and scan reading, the
/// image-size check and the warnings.
class KittiDataset : public Dataset {
 public:
  KittiDataset(DatasetLayout layout, fs::path root) : layout_(layout), root_(std::move(root)) {
    label = default_label(root_);
  }
  DatasetLayout layout() const override { return layout_; }
  const fs::path& root() const override { return root_; }
  std::size_t size() const override { return frames_.size(); }
  std::string frame_id(std::size_t index) const override { return files(index).id; }

  Frame load(std::size_t index, const LoadOptions& options) const override {
    const FrameFiles& f = files(index);
    Frame frame;
    frame.dataset = label;
    frame.id = f.id;
    frame.index = index;
    frame.timestamp = f.timestamp;
    frame.velocity_cam = f.velocity_cam;
    frame.cloud = kitti::read_velodyne_bin(f.scan);
    cv::Size size;
    if (!has_images()) {
      size = lidar_only_image_size(f);
    } else if (options.image) {
      if (!is_file(f.image)) throw DataError(f.image.string(), "image not found");
      frame.image = cv::imread(f.image.string(), cv::IMREAD_COLOR);
      if (frame.image.empty())
        throw DataError(f.image.string(), "cannot decode image (corrupt or not an image format)");
      size = frame.image.size();
    } else {
      size = kitti::image_size(f.image);
    }
    const kitti::Calibration calib = calibration(f);
    if (has_images()) check_image_size(calib, f, size);
    frame.camera = calib.camera2(size.width, size.height);
    frame.T_cam_lidar = calib.T_cam_lidar;
    if (options.ground_truth_extras && !f.side_root.empty()) load_side_files(f, size, frame);
    return frame;
  }

  std::vector<DatasetWarning> warnings() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    return warnings_;
  }

 protected:
  virtual kitti::Calibration calibration(const FrameFiles& f) const = 0;
  /// The camera's image size for a dataset without images (see Dataset::has_images()).
  virtual cv::Size lidar_only_image_size(const FrameFiles& f) const {
    throw DataError(f.image.string(), "image not found");
  }
  /// The file whose camera the image is compared with (for the warning's text).
  virtual std::string calibration_source(const FrameFiles& f) const = 0;

  void warn(const std::string& file, const std::string& message) const {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const DatasetWarning& w : warnings_)
      if (w.file == file && w.message == message) return;
    warnings_.push_back({file, message});
  }

  std::vector<FrameFiles> frames_;

 private:
  const FrameFiles& files(std::size_t index) const {
    if (index >= frames_.size())
      throw Error(fmt::format("{}: frame index {} is out of range (the dataset has {} frames)",
                              root_.string(), index, frames_.size()));
    return frames_[index];
  }

  /// The camera always takes the image's real size; a disagreement is a warning.
  void check_image_size(const kitti::Calibration& calib, const FrameFiles& f,
                        const cv::Size& size) const {
    if (calib.width > 0 && calib.height > 0) {
      if (calib.width != size.width || calib.height != size.height)
        warn(
            f.image.string(),
            fmt::format("image is {}x{} but the calibration ({}) gives {}x{}; using the "
                        "image's size",
                        size.width, size.height, calibration_source(f), calib.width, calib.height));
      return;
    }
    // Without a stated size, a principal point far from the image centre shows that the
    // calibration was made for another image size (KITTI's is within 3% of the centre).
    const double cx = calib.P[2](0, 2), cy = calib.P[2](1, 2);
    if (std::abs(cx / size.width - 0.5) > 0.25 || std::abs(cy / size.height - 0.5) > 0.25)
      warn(f.image.string(),
           fmt::format("image is {}x{} but the calibration ({}) has its principal point at "
                       "({:.1f}, {:.1f}), far from the image centre: the calibration is for a "
                       "different image size; using the image's size",
                       size.width, size.height, calibration_source(f), cx, cy));
  }

  static void check_same_size(const fs::path& path, const cv::Mat& m, const cv::Size& size) {
    check_same_size(path, m.size(), size);
  }
  static void check_same_size(const fs::path& path, const cv::Size& file_size,
                              const cv::Size& size) {
    if (file_size != size)
      throw DataError(path.string(), fmt::format("is {}x{} but the image is {}x{}", file_size.width,
                                                 file_size.height, size.width, size.height));
  }

  void load_side_files(const FrameFiles& f, const cv::Size& size, Frame& frame) const {
    const fs::path depth = f.side_root / "depth_2" / (f.stem + ".exr");
    if (is_file(depth)) {
      frame.depth = kitti::read_exr(depth, size);
      if (frame.depth.type() != CV_32F)
        throw DataError(depth.string(), "expected a single-channel float depth image");
      check_same_size(depth, frame.depth, size);
    }
    const fs::path normals = f.side_root / "normals_2" / (f.stem + ".exr");
    if (is_file(normals)) {
      frame.normals = kitti::read_exr(normals, size);
      if (frame.normals.type() != CV_32FC3)
        throw DataError(normals.string(), "expected a three-channel float normal image");
      check_same_size(normals, frame.normals, size);
    }
    auto read_mask = [&](const char* folder, cv::Mat& out) {
      const fs::path path = f.side_root / folder / (f.stem + ".png");
      if (!is_file(path)) return;
      // The PNG header first: a mask of another kind or size is refused before decoding, so
      // a corrupt header cannot make the decoder allocate what it claims.
      {
        std::ifstream in(path, std::ios::binary);
        unsigned char head[26] = {};
        in.read(reinterpret_cast<char*>(head), sizeof(head));
        static const unsigned char png[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
        if (in.gcount() != sizeof(head) || std::memcmp(head, png, 8) != 0 ||
            std::memcmp(head + 12, "IHDR", 4) != 0)
          throw DataError(path.string(), "is not a PNG file (expected a 16-bit single-channel PNG)");
        if (head[24] != 16 || head[25] != 0)
          throw DataError(path.string(),
                          fmt::format("is a PNG of bit depth {} and colour type {}; expected a "
                                      "16-bit single-channel PNG (bit depth 16, colour type 0)",
                                      head[24], head[25]));
        check_same_size(path, kitti::image_size(path), size);
      }
      out = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
      if (out.empty()) throw DataError(path.string(), "cannot decode image");
      if (out.type() != CV_16UC1)
        throw DataError(path.string(), "expected a 16-bit single-channel PNG");
      check_same_size(path, out, size);
    };
    read_mask("instance_2", frame.instance_mask);
    read_mask("semantic_2", frame.semantic_mask);
    const fs::path labels = f.side_root / "velodyne_labels" / (f.stem + ".bin");
    if (is_file(labels)) kitti::read_velodyne_labels(labels, frame.cloud);
  }

  DatasetLayout layout_;
  fs::path root_;
  mutable std::mutex mutex_;
  mutable std::vector<DatasetWarning> warnings_;
};

// ---------------------------------------------------------------------------------------------

class OdometryDataset : public KittiDataset {
 public:
  explicit OdometryDataset(const fs::path& dir) : KittiDataset(DatasetLayout::kOdometry, dir) {
    calib_path_ = dir / "calib.txt";
    calib_ = kitti::read_odometry_calib(calib_path_);
    std::vector<double> times;
    const fs::path times_path = dir / "times.txt";
    const std::vector<std::string> stems = list_stems(dir / "velodyne", ".bin");
    if (is_file(times_path)) {
      times = kitti::read_times(times_path);
      if (times.size() != stems.size())
        warn(times_path.string(),
             fmt::format("has {} lines for {} scans in velodyne/", times.size(), stems.size()));
    }
    // LiDAR-only: no PNG at all in image_2/ (a missing or empty folder). A sequence with some
    // images and not others is not LiDAR-only: its missing images stay errors.
    has_images_ = false;
    if (is_dir(dir / "image_2")) has_images_ = !list_stems(dir / "image_2", ".png").empty();
    for (std::size_t i = 0; i < stems.size(); ++i) {
      FrameFiles f;
      f.id = f.stem = stems[i];
      f.scan = dir / "velodyne" / (stems[i] + ".bin");
      f.image = dir / "image_2" / (stems[i] + ".png");
      f.side_root = dir;
      if (i < times.size()) f.timestamp = times[i];
      frames_.push_back(std::move(f));
    }
    read_velocities(dir / "poses.txt", times);
  }

  bool has_images() const override { return has_images_; }

 protected:
  // Frame::velocity_cam from poses.txt (camera poses, one line per scan) and the times: the
  // central difference of the camera positions (one-sided at the ends), in the frame's own
  // camera frame. A poses file that does not match the scans is warned about and not used.
  void read_velocities(const fs::path& poses_path, const std::vector<double>& times) {
    if (!is_file(poses_path) || frames_.size() < 2) return;
    const std::vector<SE3> poses = kitti::read_poses(poses_path);
    if (poses.size() != frames_.size() || times.size() != frames_.size()) {
      warn(poses_path.string(),
           fmt::format("has {} poses and times.txt {} times for {} scans: no ego velocity",
                       poses.size(), times.size(), frames_.size()));
      return;
    }
    for (std::size_t i = 0; i < frames_.size(); ++i) {
      const std::size_t a = i == 0 ? 0 : i - 1, b = std::min(i + 1, frames_.size() - 1);
      const double dt = times[b] - times[a];
      if (!(dt > 0)) {
        warn(poses_path.string(), fmt::format("times.txt does not increase at scan {} ({} to "
                                              "{} s): no ego velocity",
                                              frames_[i].id, times[a], times[b]));
        for (FrameFiles& f : frames_) f.velocity_cam.reset();
        return;
      }
      const Vec3 v_world = (poses[b].translation() - poses[a].translation()) / dt;
      frames_[i].velocity_cam = poses[i].linear().transpose() * v_world;
    }
  }

  kitti::Calibration calibration(const FrameFiles&) const override { return calib_; }
  std::string calibration_source(const FrameFiles&) const override { return calib_path_.string(); }
  cv::Size lidar_only_image_size(const FrameFiles&) const override {
    if (calib_.width > 0 && calib_.height > 0) return {calib_.width, calib_.height};
    // The size that centres P2's principal point (pixel centres at integer coordinates).
    const double cx = calib_.P[2](0, 2), cy = calib_.P[2](1, 2);
    const int width = static_cast<int>(std::lround(2.0 * cx + 1.0));
    const int height = static_cast<int>(std::lround(2.0 * cy + 1.0));
    if (width < 1 || height < 1)
      throw DataError(calib_path_.string(), 0, "P2",
                      fmt::format("principal point ({}, {}) gives no image size for this "
                                  "LiDAR-only sequence; add 'S_rect_02: W H'",
                                  cx, cy));
    return {width, height};
  }

 private:
  fs::path calib_path_;
  kitti::Calibration calib_;
  bool has_images_ = true;
};

class ObjectDataset : public KittiDataset {
 public:
  explicit ObjectDataset(const fs::path& dir) : KittiDataset(DatasetLayout::kObject, dir) {
    for (const char* sub : {"calib", "velodyne", "image_2"})
      if (!is_dir(dir / sub))
        throw DataError(dir.string(),
                        fmt::format("object layout needs calib/, velodyne/ and image_2/; '{}/' "
                                    "is missing",
                                    sub));
    for (const std::string& stem : list_stems(dir / "velodyne", ".bin")) {
      FrameFiles f;
      f.id = f.stem = stem;
      f.scan = dir / "velodyne" / (stem + ".bin");
      f.image = dir / "image_2" / (stem + ".png");
      f.calib = dir / "calib" / (stem + ".txt");
      frames_.push_back(std::move(f));
    }
  }

 protected:
  kitti::Calibration calibration(const FrameFiles& f) const override {
    return kitti::read_object_calib(f.calib);
  }
  std::string calibration_source(const FrameFiles& f) const override { return f.calib.string(); }
};

class RawDataset : public KittiDataset {
 public:
  /// `drives`: the *_sync folders, all of one day, whose calibration is in `day_dir`.
  RawDataset(const fs::path& root, const fs::path& day_dir, const std::vector<fs::path>& drives)
      : KittiDataset(DatasetLayout::kRaw, root) {
    calib_dir_ = day_dir;
    calib_ = kitti::read_raw_calib(day_dir);
    for (const fs::path& drive : drives) {
      const fs::path scans = drive / "velodyne_points" / "data";
      const fs::path images = drive / "image_02" / "data";
      if (!is_dir(scans))
        throw DataError(drive.string(), "raw drive has no velodyne_points/data/ folder");
      const std::vector<std::string> stems = list_stems(scans, ".bin");
      std::vector<double> times;
      for (const fs::path& stamp_file :
           {drive / "image_02" / "timestamps.txt", drive / "velodyne_points" / "timestamps.txt"}) {
        if (!is_file(stamp_file)) continue;
        times = read_raw_timestamps(stamp_file);
        if (times.size() < stems.size())
          warn(stamp_file.string(),
               fmt::format("has {} timestamps for {} scans", times.size(), stems.size()));
        break;
      }
      for (const std::string& stem : stems) {
        FrameFiles f;
        f.stem = stem;
        f.id = drives.size() == 1 ? stem : drive.filename().string() + "/" + stem;
        f.scan = scans / (stem + ".bin");
        f.image = images / (stem + ".png");
        // KITTI raw names frames by their index in the drive, so the index finds the stamp.
        const auto k = static_cast<std::size_t>(std::strtoull(stem.c_str(), nullptr, 10));
        if (k < times.size()) f.timestamp = times[k];
        frames_.push_back(std::move(f));
      }
    }
  }

 protected:
  kitti::Calibration calibration(const FrameFiles&) const override { return calib_; }
  std::string calibration_source(const FrameFiles&) const override {
    return (calib_dir_ / "calib_cam_to_cam.txt").string() + " S_rect_02";
  }

 private:
  fs::path calib_dir_;
  kitti::Calibration calib_;
};

// ---------------------------------------------------------------------------------------------
// Detection

bool looks_odometry(const fs::path& p) {
  return is_file(p / "calib.txt") && is_dir(p / "velodyne");
}
bool looks_object(const fs::path& p) {
  return is_dir(p / "calib") && is_dir(p / "velodyne") && is_dir(p / "image_2");
}
bool looks_raw_drive(const fs::path& p) {
  return is_dir(p / "velodyne_points" / "data");
}
bool has_raw_calib(const fs::path& p) {
  return is_file(p / "calib_cam_to_cam.txt") && is_file(p / "calib_velo_to_cam.txt");
}

std::vector<fs::path> sorted_subdirs(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.is_directory()) out.push_back(entry.path());
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<fs::path> raw_drives(const fs::path& day) {
  std::vector<fs::path> drives;
  for (const fs::path& sub : sorted_subdirs(day))
    if (looks_raw_drive(sub)) drives.push_back(sub);
  return drives;
}

}  // namespace

std::unique_ptr<Dataset> open_dataset(const fs::path& path) {
  if (!fs::exists(path)) throw DataError(path.string(), "no such dataset directory");
  if (!is_dir(path)) throw DataError(path.string(), "expected a dataset directory, not a file");
  const fs::path dir = fs::weakly_canonical(path);

  if (looks_odometry(dir)) return std::make_unique<OdometryDataset>(dir);
  if (looks_object(dir)) return std::make_unique<ObjectDataset>(dir);
  if (looks_raw_drive(dir)) {
    for (const fs::path& day : {dir.parent_path(), dir})
      if (has_raw_calib(day)) return std::make_unique<RawDataset>(dir, day, std::vector{dir});
    throw DataError(dir.string(),
                    "raw drive (velodyne_points/data/) without calib_cam_to_cam.txt and "
                    "calib_velo_to_cam.txt in it or in its parent day folder");
  }
  if (has_raw_calib(dir)) {
    const std::vector<fs::path> drives = raw_drives(dir);
    if (drives.empty())
      throw DataError(dir.string(),
                      "raw day folder has calib_cam_to_cam.txt and calib_velo_to_cam.txt but no "
                      "*_sync drive with velodyne_points/data/");
    return std::make_unique<RawDataset>(dir, dir, drives);
  }
  if (is_dir(dir / "sequences")) {
    std::vector<fs::path> sequences;
    for (const fs::path& sub : sorted_subdirs(dir / "sequences"))
      if (looks_odometry(sub)) sequences.push_back(sub);
    if (sequences.size() == 1) return std::make_unique<OdometryDataset>(sequences[0]);
    if (sequences.size() > 1) {
      std::string names;
      for (const fs::path& s : sequences) names += " " + s.filename().string();
      throw DataError(dir.string(), fmt::format("holds {} odometry sequences; open one of "
                                                "sequences/{{{} }}",
                                                sequences.size(), names));
    }
  }
  for (const char* split : {"training", "testing"})
    if (looks_object(dir / split)) return std::make_unique<ObjectDataset>(dir / split);

  throw DataError(dir.string(),
                  "unknown dataset layout; tried KITTI odometry (calib.txt and velodyne/, or "
                  "sequences/NN/), raw (a YYYY_MM_DD day folder with calib_cam_to_cam.txt, "
                  "calib_velo_to_cam.txt and *_sync/velodyne_points/data/) and object "
                  "(calib/, velodyne/ and image_2/, or training/ or testing/ holding them)");
}

// ---------------------------------------------------------------------------------------------
// Writer

OdometryWriter::OdometryWriter(fs::path sequence_dir, kitti::Calibration calib)
    : dir_(std::move(sequence_dir)), calib_(std::move(calib)) {
  fs::create_directories(dir_ / "velodyne");
  fs::create_directories(dir_ / "image_2");
}

std::string OdometryWriter::frame_name(std::size_t index) {
  return fmt::format("{:06d}", index);
}

void OdometryWriter::write_frame(std::size_t index, const cv::Mat& image_bgr,
                                 const PointCloud& cloud) const {
  cloud.check_consistent();
  const std::string name = frame_name(index);
  if (!image_bgr.empty()) write_image_atomic(dir_ / "image_2" / (name + ".png"), image_bgr);
  kitti::write_velodyne_bin(dir_ / "velodyne" / (name + ".bin"), cloud);
  if (!cloud.label.empty() || !cloud.instance.empty() || !cloud.range_true.empty() ||
      !cloud.time.empty())
    kitti::write_velodyne_labels(dir_ / "velodyne_labels" / (name + ".bin"), cloud);
}

void OdometryWriter::write_ground_truth(std::size_t index, const Frame& frame) const {
  const std::string name = frame_name(index);
  if (!frame.depth.empty()) kitti::write_exr(dir_ / "depth_2" / (name + ".exr"), frame.depth);
  if (!frame.normals.empty()) kitti::write_exr(dir_ / "normals_2" / (name + ".exr"), frame.normals);
  auto write_mask = [&](const char* folder, const cv::Mat& mask) {
    if (mask.empty()) return;
    if (mask.type() != CV_16UC1)
      throw Error(fmt::format("{}: masks are written as 16-bit single-channel PNGs", folder));
    write_image_atomic(dir_ / folder / (name + ".png"), mask);
  };
  write_mask("instance_2", frame.instance_mask);
  write_mask("semantic_2", frame.semantic_mask);
}

void OdometryWriter::write_metadata(const std::vector<double>& times,
                                    const std::vector<SE3>& poses) const {
  kitti::write_odometry_calib(dir_ / "calib.txt", calib_);
  kitti::write_times(dir_ / "times.txt", times);
  if (!poses.empty()) kitti::write_poses(dir_ / "poses.txt", poses);
}

}  // namespace calibench
