// calibench overlay DATASET --frame N [--decalib DEG,M --seed S --protocol P] --out x.png
#include <cstdint>
#include <memory>
#include <optional>

#include <fmt/format.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/defaults.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/overlay.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

constexpr double kDegPerRad = 57.29577951308232;

struct OverlayOptions {
  std::string dataset;
  std::size_t frame = 0;
  std::string decalib;  ///< "DEG,M"; empty draws the ground truth
  std::uint64_t seed = 0;
  std::string protocol = to_string(kDefaultProtocol);
  std::uint64_t trial = 0;
  int radius = OverlaySettings{}.point_radius_px;
  double near_m = OverlaySettings{}.near_m;
  double far_m = OverlaySettings{}.far_m;
  std::string out;
};

int run_overlay(const OverlayOptions& o) {
  // Validate everything before reading any data.
  std::optional<DecalibrationSampler> sampler;
  if (!o.decalib.empty())
    sampler.emplace(DecalibRange::parse(o.decalib), parse_protocol(o.protocol), o.seed);
  const std::string ext = fs::path(o.out).extension().string();
  if (ext != ".png" && ext != ".jpg" && ext != ".jpeg")
    throw ConfigError(fmt::format("--out {}: expected a .png or .jpg file", o.out));
  if (o.radius < 0) throw ConfigError("--radius must be >= 0");
  if (!(o.far_m > o.near_m)) throw ConfigError("--far must be greater than --near");

  const auto dataset = open_dataset(o.dataset);
  if (o.frame >= dataset->size())
    throw ConfigError(fmt::format("--frame {}: {} has frames 0..{}", o.frame,
                                  dataset->root().string(),
                                  static_cast<long long>(dataset->size()) - 1));
  const Frame frame = dataset->load(o.frame);
  SE3 T = frame.T_cam_lidar;
  if (sampler) T = sampler->perturb(frame.T_cam_lidar, o.trial);

  OverlaySettings settings;
  settings.point_radius_px = o.radius;
  settings.near_m = o.near_m;
  settings.far_m = o.far_m;
  const OverlayResult result = draw_overlay(frame, T, settings);
  write_image_atomic(o.out, result.image);

  fmt::print("frame    {} ({} of {}), {}x{}, {} points\n", frame.id, o.frame, dataset->size(),
             frame.camera.width, frame.camera.height, frame.cloud.size());
  if (sampler) {
    const SE3 delta = T * frame.T_cam_lidar.inverse();
    fmt::print("extrinsic decalibrated: {} {} seed {} trial {}: {:.3f} deg, {:.2f} cm\n",
               sampler->range().label(), to_string(sampler->protocol()), o.seed, o.trial,
               rotation_angle(delta.linear()) * kDegPerRad, delta.translation().norm() * 100.0);
  } else {
    fmt::print("extrinsic ground truth\n");
  }
  fmt::print("drawn    {} points ({:.1f}% of the scan; {} behind, {} outside)\n", result.n_drawn,
             100.0 * result.projection.fraction_in_image(), result.projection.n_behind,
             result.projection.n_outside);
  fmt::print("wrote    {}\n", o.out);
  for (const DatasetWarning& w : dataset->warnings())
    fmt::print("warning  {}: {}\n", w.file, w.message);
  return 0;
}

CALIBENCH_COMMAND(
    "overlay",
    "Draw a frame's LiDAR points, coloured by depth, on its image with the ground-truth or a "
    "sampled decalibrated extrinsic",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<OverlayOptions>();
      sub.add_option("dataset", o->dataset, "Dataset folder (any KITTI layout)")
          ->required()
          ->check(CLI::ExistingDirectory);
      sub.add_option("--frame", o->frame, "Frame index (0-based, in file name order)")->required();
      CLI::Option* decalib =
          sub.add_option("--decalib", o->decalib,
                         "Perturb the ground truth: max rotation (deg) and translation (m), "
                         "e.g. 10,0.5");
      sub.add_option("--seed", o->seed, "Seed of the decalibration sampler")
          ->needs(decalib)
          ->capture_default_str();
      sub.add_option("--protocol", o->protocol,
                     "Decalibration protocol: uniform (per axis), magnitude, fixed")
          ->needs(decalib)
          ->capture_default_str();
      sub.add_option("--trial", o->trial, "Sample index within the seed")
          ->needs(decalib)
          ->capture_default_str();
      sub.add_option("--radius", o->radius, "Point radius in pixels")->capture_default_str();
      sub.add_option("--near", o->near_m, "Depth (m) drawn red")->capture_default_str();
      sub.add_option("--far", o->far_m, "Depth (m) drawn blue")->capture_default_str();
      sub.add_option("--out", o->out, "Output image (.png or .jpg)")->required();
      return [o] { return run_overlay(*o); };
    });

}  // namespace
}  // namespace calibench::cli
