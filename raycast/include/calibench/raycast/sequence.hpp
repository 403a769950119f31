#pragma once
// A KITTI-odometry-layout sequence of simulated sweeps: velodyne/NNNNNN.bin through core's
// writer, velodyne_labels/NNNNNN.bin (semantic, instance, noise-free range, time), calib.txt,
// times.txt, poses.txt and manifest.json. No images: `calibench generate` (render module)
// writes full sequences with camera images.
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>

#include <opencv2/core.hpp>

#include "calibench/core/progress.hpp"
#include "calibench/raycast/lidar.hpp"

namespace calibench::raycast {

struct LidarSequenceSettings {
  std::size_t frames = 10;
  double frame_interval_s = 0.1;  ///< sweep start to sweep start (s); KITTI: 0.1
  /// Time of the first sweep's first firing; NaN = the trajectory's start.
  double start_time_s = std::numeric_limits<double>::quiet_NaN();
  std::string lidar;       ///< preset or beam table; empty = the scene rig's
  std::uint64_t seed = 0;  ///< 0 = the scene's seed
  LidarSimSettings sim;
  /// Also write birds_eye/NNNNNN.png (a top view coloured by intensity) for inspection.
  bool birds_eye = false;
};

struct LidarSequenceResult {
  fs::path dir;
  std::size_t frames = 0;
  std::size_t points = 0;         ///< over all frames
  std::size_t triangles = 0;      ///< of the scene
  double build_seconds = 0.0;     ///< Embree world
  double simulate_seconds = 0.0;  ///< all sweeps
};

/// Simulate and write the sequence. Frame k's sweep starts at start + k * interval and its
/// random numbers come from mix_seed(seed, 0x5EE9, k). Poses are KITTI's: camera-0 poses in
/// the first frame's camera-0 frame, at each sweep's reference time.
LidarSequenceResult generate_lidar_sequence(const scenes::Scene& scene,
                                            const LidarSequenceSettings& settings,
                                            const fs::path& out_dir,
                                            const ProgressCallback& progress = {});

struct BirdsEyeSettings {
  double extent_m = 40.0;      ///< half width of the square view (m)
  int size_px = 1200;          ///< image width and height
  double max_intensity = 0.6;  ///< intensity mapped to the top of the colour map
  int point_px = 2;            ///< each point is drawn as a square of this size
};

/// A top view of a sweep (x up, y left), points coloured by intensity, on black.
cv::Mat render_birds_eye(const PointCloud& cloud, const BirdsEyeSettings& settings = {});

}  // namespace calibench::raycast
