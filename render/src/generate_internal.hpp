#pragma once
// What the generator's three sources share (internal to render): the random streams of one
// seed, the sequence's file layout, and small helpers. generate_settings.cpp holds the
// settings and presets, generate.cpp the SequenceGenerator (frames), generate_sequence.cpp the
// manifest, resume and generate_sequence.
#include <chrono>
#include <cstdint>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/point_cloud.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::render::detail {

// Independent random streams of one seed (mix_seed(seed, stream, index)).
inline constexpr std::uint64_t kStreamScene = 0x5C3E;
inline constexpr std::uint64_t kStreamSun = 0x5E11;
inline constexpr std::uint64_t kStreamExtrinsic = 0xE871;
inline constexpr std::uint64_t kStreamLidar = 0x11DA;
inline constexpr std::uint64_t kStreamNoise = 0x9015;
inline constexpr std::uint64_t kStreamDomain = 0xD0DA;
inline constexpr std::uint64_t kStreamMount = 0x3A07;

inline constexpr const char* kManifest = "manifest.json";
inline constexpr const char* kGenerator = "calibench generate";
// Bumped whenever the files a given manifest produces change.
inline constexpr int kFormatVersion = 1;

inline const char* const kFrameDirs[] = {"image_2",    "velodyne",   "depth_2",        "normals_2",
                                  "instance_2", "semantic_2", "velodyne_labels"};
inline const char* const kFrameExt[] = {".png", ".bin", ".exr", ".exr", ".png", ".png", ".bin"};


using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}


/// FNV-1a 64 of a file's bytes, as hex: detects a scene file edited since generation.
inline std::string digest(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return fmt::format("{:016x}", h);
}

inline nlohmann::json matrix_json(const SE3& T) {
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(T.matrix()(r, c));
  return a;
}

/// calib.txt of a generated frame: P2 the rendered camera, P0..P3 KITTI's rig.
kitti::Calibration make_calibration(const CameraModel& cam, const SE3& T_cam_lidar);

}  // namespace calibench::render::detail
