#include "calibench/raycast/sequence.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/version.hpp"

namespace calibench::raycast {

namespace {

constexpr std::uint64_t kStreamSweep = 0x5EE9;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// KITTI 2011_09_26 rectified projections (calib_cam_to_cam.txt, P_rect_00..03): calib.txt
// needs P0..P3; a LiDAR-only sequence has no camera of its own.
kitti::Calibration kitti_calibration(const SE3& T_cam_lidar) {
  kitti::Calibration calib;
  const double fx = 721.5377, cx = 609.5593, cy = 172.854;
  const double offsets[4][3] = {{0.0, 0.0, 0.0},
                                {-387.5744, 0.0, 0.0},
                                {44.85728, 0.2163791, 0.002745884},
                                {-339.5242, 2.199936, 0.002729905}};
  for (int i = 0; i < 4; ++i) {
    calib.P[i] << fx, 0, cx, offsets[i][0], 0, fx, cy, offsets[i][1], 0, 0, 1, offsets[i][2];
  }
  calib.T_cam_lidar = T_cam_lidar;
  calib.width = 1242;
  calib.height = 375;
  return calib;
}

nlohmann::json settings_json(const LidarSimSettings& s) {
  return {{"range_noise", s.range_noise},
          {"range_noise_sigma_m", s.range_noise_sigma_m},
          {"range_quantisation", s.range_quantisation},
          {"intensity_model",
           s.intensity_model == IntensityModel::kPhysical ? "physical" : "range-only"},
          {"intensity_cos_exponent", s.intensity_cos_exponent},
          {"intensity_attenuation_per_m", s.intensity_attenuation_per_m},
          {"retro_gain", s.retro_gain},
          {"intensity_quantisation", s.intensity_quantisation},
          {"drop_random_probability", s.drop_random_probability},
          {"drop_low_intensity", s.drop_low_intensity},
          {"drop_low_intensity_limit", s.drop_low_intensity_limit},
          {"drop_low_intensity_zero", s.drop_low_intensity_zero},
          {"drop_grazing", s.drop_grazing},
          {"max_incidence_rad", s.max_incidence_rad},
          {"drop_beyond_max_range", s.drop_beyond_max_range},
          {"sub_rays", s.sub_rays},
          {"timestamps", s.timestamps},
          {"motion_distortion", s.motion_distortion},
          {"deskew", s.deskew},
          {"ground_truth", s.ground_truth}};
}

}  // namespace

LidarSequenceResult generate_lidar_sequence(const scenes::Scene& scene,
                                            const LidarSequenceSettings& settings,
                                            const fs::path& out_dir,
                                            const ProgressCallback& progress) {
  if (settings.frames == 0) throw ConfigError("generate-lidar: frames must be >= 1");
  if (!(settings.frame_interval_s > 0.0))
    throw ConfigError("generate-lidar: frame_interval_s must be > 0");
  LidarSequenceResult result;
  result.dir = out_dir;
  const auto t_build = std::chrono::steady_clock::now();
  const World world(scene);
  result.build_seconds = seconds_since(t_build);
  result.triangles = world.triangle_count();
  const std::string lidar_name = settings.lidar.empty() ? scene.rig.lidar : settings.lidar;
  const std::unique_ptr<LidarModel> lidar = make_lidar(lidar_name);
  const LidarSimulator simulator(world, *lidar, scene.trajectory, scene.rig.T_vehicle_lidar,
                                 settings.sim);
  const std::uint64_t seed = settings.seed != 0 ? settings.seed : scene.seed;
  const double start =
      std::isnan(settings.start_time_s) ? scene.trajectory.start_time() : settings.start_time_s;

  fs::create_directories(out_dir);
  const OdometryWriter writer(out_dir, kitti_calibration(scene.rig.T_cam_lidar));
  std::vector<double> times;
  std::vector<SE3> poses;
  SE3 T_world_cam0_first = SE3::Identity();
  const SE3 T_lidar_cam = scene.rig.T_cam_lidar.inverse();
  SweepResult sweep;  // reused: fresh buffers per sweep cost page faults
  for (std::size_t k = 0; k < settings.frames; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    simulator.simulate_into(start + static_cast<double>(k) * settings.frame_interval_s,
                            mix_seed(seed, kStreamSweep, k), sweep);
    result.simulate_seconds += seconds_since(t0);
    writer.write_frame(k, cv::Mat(), sweep.cloud);
    if (settings.birds_eye)
      write_image_atomic(out_dir / "birds_eye" / (OdometryWriter::frame_name(k) + ".png"),
                         render_birds_eye(sweep.cloud));
    const SE3 T_world_cam = sweep.T_world_lidar_reference * T_lidar_cam;
    if (k == 0) T_world_cam0_first = T_world_cam;
    poses.push_back(T_world_cam0_first.inverse() * T_world_cam);
    times.push_back(sweep.reference_time_s - start);
    result.points += sweep.cloud.size();
    ++result.frames;
    if (progress) progress(k + 1, settings.frames, fmt::format("frame {}", k));
  }
  writer.write_metadata(times, poses);
  {
    // No image tells the camera's size, so calib.txt states it (read by open_dataset; KITTI
    // tools that look up P0..P3 and Tr ignore the extra key).
    const kitti::Calibration calib = kitti_calibration(scene.rig.T_cam_lidar);
    const fs::path calib_path = out_dir / "calib.txt";
    write_file_atomic(calib_path,
                      read_file(calib_path) + fmt::format("S_rect_02: {:.12e} {:.12e}\n",
                                                          static_cast<double>(calib.width),
                                                          static_cast<double>(calib.height)));
  }

  nlohmann::json manifest = {
      {"calibench_version", version()},
      {"generator", "generate-lidar"},
      {"scene", scene.name},
      {"scene_file", scene.source.string()},
      {"scene_seed", scene.seed},
      {"seed", seed},
      {"lidar", lidar->name()},
      {"frames", settings.frames},
      {"frame_interval_s", settings.frame_interval_s},
      {"start_time_s", start},
      {"triangles", result.triangles},
      {"points", result.points},
      {"lidar_settings", settings_json(settings.sim)},
      {"T_cam_lidar", std::vector<double>(scene.rig.T_cam_lidar.matrix().data(),
                                          scene.rig.T_cam_lidar.matrix().data() + 16)},
      {"T_vehicle_lidar", std::vector<double>(scene.rig.T_vehicle_lidar.matrix().data(),
                                              scene.rig.T_vehicle_lidar.matrix().data() + 16)},
      {"matrix_layout", "column-major 4x4"},
      {"machine", machine_description()},
  };
  write_file_atomic(out_dir / "manifest.json", manifest.dump(2));
  return result;
}

cv::Mat render_birds_eye(const PointCloud& cloud, const BirdsEyeSettings& settings) {
  const int n = settings.size_px;
  cv::Mat gray(n, n, CV_8UC1, cv::Scalar(0));
  cv::Mat mask(n, n, CV_8UC1, cv::Scalar(0));
  const double scale = n / (2.0 * settings.extent_m);
  for (const LidarPoint& p : cloud.points) {
    // x forward is up in the image, y left is left.
    const int col = static_cast<int>(std::floor((settings.extent_m - p.y) * scale));
    const int row = static_cast<int>(std::floor((settings.extent_m - p.x) * scale));
    if (col < 0 || row < 0 || col >= n || row >= n) continue;
    const double v = std::clamp(p.intensity / settings.max_intensity, 0.0, 1.0);
    const auto level = static_cast<unsigned char>(40 + 215 * v);
    for (int dr = 0; dr < settings.point_px; ++dr)
      for (int dc = 0; dc < settings.point_px; ++dc) {
        if (row + dr >= n || col + dc >= n) continue;
        auto& g = gray.at<unsigned char>(row + dr, col + dc);
        g = std::max(g, level);
        mask.at<unsigned char>(row + dr, col + dc) = 255;
      }
  }
  cv::Mat colour;
  cv::applyColorMap(gray, colour, cv::COLORMAP_TURBO);
  cv::Mat out(n, n, CV_8UC3, cv::Scalar(0, 0, 0));
  colour.copyTo(out, mask);
  // The sensor and a 10 m scale bar.
  cv::circle(out, {n / 2, n / 2}, 4, cv::Scalar(255, 255, 255), cv::FILLED);
  cv::line(out, {20, n - 20}, {20 + static_cast<int>(10 * scale), n - 20},
           cv::Scalar(255, 255, 255), 2);
  cv::putText(out, "10 m", {20, n - 30}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255),
              1);
  return out;
}

}  // namespace calibench::raycast
