// A sequence on disk (generate.hpp): the manifest, resume, generate_sequence over the frames
// on parallel_for workers, and regenerating a frame from a manifest.
#include "calibench/render/generate.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <exception>
#include <mutex>
#include <sstream>

#include <fmt/format.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/parallel.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/version.hpp"
#include "calibench/render/png.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "generate_internal.hpp"

namespace calibench::render {

using namespace detail;

// ---------------------------------------------------------------------------------------------

namespace {

nlohmann::json make_manifest(const SequenceGenerator& gen, const std::string& started,
                             bool complete) {
  const GenerateSettings& s = gen.settings();
  nlohmann::json m;
  m["generator"] = kGenerator;
  m["format_version"] = kFormatVersion;
  m["calibench_version"] = version();
  m["machine"] = machine_description();
  m["seed"] = s.seed;
  m["settings"] = settings_to_json(s);
  m["scene_path"] = gen.scene_path().string();
  m["scene_digest"] = gen.scene_digest();
  const CameraModel& c = gen.camera();
  m["camera"] = {{"width", c.width},
                 {"height", c.height},
                 {"fx", c.fx},
                 {"fy", c.fy},
                 {"cx", c.cx},
                 {"cy", c.cy},
                 {"offset", {c.offset.x(), c.offset.y(), c.offset.z()}}};
  m["T_cam_lidar"] = matrix_json(gen.T_cam_lidar());
  m["T_vehicle_lidar"] = matrix_json(gen.T_vehicle_lidar());
  m["frames"] = s.frames;
  if (s.randomization.enabled) {
    // What was drawn (a pure function of the seed, recorded for the reader).
    nlohmann::json draws = nlohmann::json::array();
    const std::size_t n = s.randomization.per_frame ? s.frames : 1;
    for (std::size_t k = 0; k < n; ++k) draws.push_back(to_json(gen.domain_draw(k)));
    m["randomization"] = {
        {"seed", s.seed}, {"per_frame", s.randomization.per_frame}, {"draws", draws}};
  }
  m["started_utc"] = started;
  m["finished_utc"] = complete ? nlohmann::json(utc_now()) : nlohmann::json(nullptr);
  m["complete"] = complete;
  return m;
}

/// The first key whose value differs between two JSON objects ("render.gamma"), or "".
std::string first_difference(const nlohmann::json& a, const nlohmann::json& b,
                             const std::string& prefix = "") {
  if (a.is_object() && b.is_object()) {
    for (auto it = a.begin(); it != a.end(); ++it) {
      const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
      if (!b.contains(it.key())) return key;
      const std::string d = first_difference(*it, b.at(it.key()), key);
      if (!d.empty()) return d;
    }
    for (auto it = b.begin(); it != b.end(); ++it)
      if (!a.contains(it.key())) return prefix.empty() ? it.key() : prefix + "." + it.key();
    return "";
  }
  return a == b ? "" : (prefix.empty() ? "(root)" : prefix);
}

/// Remove what a previous generation wrote into dir (and nothing else).
void remove_previous(const fs::path& dir) {
  for (const char* sub : kFrameDirs) fs::remove_all(dir / sub);
  for (const char* file : {"calib.txt", "times.txt", "poses.txt", kManifest})
    fs::remove(dir / file);
}

bool non_empty_dir(const fs::path& dir) {
  return fs::is_directory(dir) && fs::directory_iterator(dir) != fs::directory_iterator();
}

}  // namespace

nlohmann::json read_manifest(const fs::path& path) {
  const fs::path file = fs::is_directory(path) ? path / kManifest : path;
  if (!fs::exists(file))
    throw DataError(file.string(), "no manifest.json (not a generated sequence?)");
  try {
    nlohmann::json m = nlohmann::json::parse(read_file(file));
    if (m.value("generator", "") != kGenerator)
      throw DataError(file.string(), "not a calibench generate manifest ('generator' field)");
    return m;
  } catch (const nlohmann::json::exception& e) {
    throw DataError(file.string(), fmt::format("invalid JSON: {}", e.what()));
  }
}

GenerateResult generate_sequence(const GenerateSettings& settings,
                                 const ProgressCallback& progress) {
  const auto t_start = Clock::now();
  settings.validate();
  if (settings.out_dir.empty()) throw ConfigError("generate: no output folder given");
  const fs::path dir = settings.out_dir;
  std::string started = utc_now();

  if (fs::exists(dir) && !fs::is_directory(dir))
    throw ConfigError(
        fmt::format("generate: output '{}' exists and is not a folder", dir.string()));
  const bool has_manifest = fs::exists(dir / kManifest);
  if (settings.resume && has_manifest) {
    const nlohmann::json old = read_manifest(dir);
    // The frame count may grow: frames do not depend on how many follow them.
    // The old settings read back and written again: keys added since take their defaults.
    nlohmann::json before = settings_to_json(settings_from_json(old.at("settings"), kManifest)),
                   now = settings_to_json(settings);
    before.erase("frames");
    now.erase("frames");
    const std::string diff = first_difference(before, now);
    if (!diff.empty())
      throw ConfigError(fmt::format(
          "generate --resume: settings differ from {} at '{}'; use the same options, or --force",
          (dir / kManifest).string(), diff));
    started = old.value("started_utc", started);
  } else if (settings.resume && non_empty_dir(dir)) {
    throw ConfigError(fmt::format(
        "generate --resume: '{}' has no manifest.json, so it is not a sequence to resume",
        dir.string()));
  } else if (!settings.force && non_empty_dir(dir)) {
    throw ConfigError(fmt::format(
        "generate: output folder '{}' exists and is not empty; pass --resume to continue it or "
        "--force to overwrite it",
        dir.string()));
  }
  // Everything is resolved (scene, camera, LiDAR) before the folder is touched, so bad
  // settings leave it as it was.
  const SequenceGenerator gen(settings);
  if (settings.force && !settings.resume) remove_previous(dir);
  fs::create_directories(dir);
  write_file_atomic(dir / kManifest, make_manifest(gen, started, false).dump(2) + "\n");

  GenerateResult result;
  result.dir = dir;
  result.frames = settings.frames;
  result.camera = gen.camera();
  result.T_cam_lidar = gen.T_cam_lidar();
  result.scene_triangles = gen.scene_triangles();

  std::vector<std::size_t> todo;
  for (std::size_t k = 0; k < settings.frames; ++k) {
    if (settings.resume && SequenceGenerator::frame_complete(dir, k))
      ++result.frames_resumed;
    else
      todo.push_back(k);
  }
  // Frames side by side, one per worker, and the threads left over inside each frame.
  const int threads = resolve_threads(settings.threads);
  const int workers = parallel_workers(todo.size(), threads);
  const int inner = std::max(1, threads / workers);
  result.threads = threads;

  std::vector<double> times(settings.frames);
  std::vector<SE3> poses(settings.frames);
  std::mutex mutex;
  std::size_t done = result.frames_resumed;
  if (progress) progress(done, settings.frames, "starting");
  std::vector<GeneratedFrame> buffers(static_cast<std::size_t>(workers));  // one per worker
  parallel_for(todo.size(), workers, [&](std::size_t i, int worker) {
    GeneratedFrame& f = buffers[static_cast<std::size_t>(worker)];
    gen.frame(todo[i], inner, f);
    gen.write_frame(f, dir);
    const std::lock_guard<std::mutex> lock(mutex);
    result.timings += f.timings;
    result.points += f.cloud.size();
    ++result.frames_written;
    ++done;
    if (progress) progress(done, settings.frames, fmt::format("frame {}", f.index));
  });

  // Metadata last: image times and camera-0 poses relative to frame 0 (KITTI's poses.txt).
  const SE3 T0_inv = gen.T_world_cam(0).inverse();
  for (std::size_t k = 0; k < settings.frames; ++k) {
    times[k] = gen.image_time(k);
    poses[k] = T0_inv * gen.T_world_cam(k);
  }
  const OdometryWriter writer(dir, make_calibration(gen.camera(), gen.T_cam_lidar()));
  writer.write_metadata(times, poses);
  write_file_atomic(dir / kManifest, make_manifest(gen, started, true).dump(2) + "\n");
  result.seconds = seconds_since(t_start);
  return result;
}

namespace {

std::unique_ptr<SequenceGenerator> generator_from_manifest(const nlohmann::json& manifest,
                                                           std::size_t k) {
  if (manifest.value("format_version", 0) != kFormatVersion)
    throw ConfigError(fmt::format("regenerate: manifest format {} is not this generator's ({})",
                                  manifest.value("format_version", 0), kFormatVersion));
  GenerateSettings s = settings_from_json(manifest.at("settings"), "manifest.settings");
  if (k >= s.frames)
    throw ConfigError(
        fmt::format("regenerate: frame {} is out of range (sequence has {} frames)", k, s.frames));
  auto gen = std::make_unique<SequenceGenerator>(s);
  if (gen->scene_digest() != manifest.value("scene_digest", ""))
    throw ConfigError(fmt::format(
        "regenerate: scene file {} changed since the sequence was generated (digest {} vs {})",
        gen->scene_path().string(), gen->scene_digest(), manifest.value("scene_digest", "")));
  return gen;
}

}  // namespace

GeneratedFrame regenerate_frame(const nlohmann::json& manifest, std::size_t k, int threads) {
  return generator_from_manifest(manifest, k)->frame(k, threads);
}

void regenerate_frame_to(const fs::path& sequence_dir, std::size_t k, const fs::path& out_dir,
                         int threads) {
  const nlohmann::json manifest = read_manifest(sequence_dir);
  const auto gen = generator_from_manifest(manifest, k);
  GeneratedFrame f = gen->frame(k, threads);
  gen->write_frame(f, out_dir);
}


}  // namespace calibench::render
