// calibench inspect DATASET: layout, frames, points per scan, share of points in the image.
#include <algorithm>
#include <memory>

#include <unistd.h>

#include <fmt/format.h>

#include "calibench/core/dataset.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct InspectOptions {
  std::string dataset;
  std::size_t frames = DatasetSummarySettings{}.max_frames;
  bool no_images = false;
};

int run_inspect(const InspectOptions& o) {
  const auto dataset = open_dataset(o.dataset);
  DatasetSummarySettings settings;
  settings.max_frames = o.frames;
  settings.read_images = !o.no_images;
  // In a terminal always; in logs only when the pass is long enough to want one.
  const std::size_t n_read = o.frames == 0 ? dataset->size() : std::min(o.frames, dataset->size());
  ProgressBar bar("inspect", ::isatty(::fileno(stderr)) != 0 || n_read >= 100);
  const DatasetSummary s = summarize_dataset(*dataset, settings, bar.callback());
  bar.finish();

  fmt::print("dataset  {}\nroot     {}\nlayout   KITTI {}\nframes   {}", s.label, s.root.string(),
             to_string(s.layout), s.n_frames);
  if (s.frames.size() < s.n_frames)
    fmt::print(" ({} read, evenly spaced; --frames 0 reads all)", s.frames.size());
  // A LiDAR-only sequence: the share in the image is that of calib.txt's camera.
  if (!s.has_images) fmt::print("\nimages   none (LiDAR-only; the camera of calib.txt)");
  fmt::print("\n\n{:<28} {:>9} {:>9} {:>7}  {:<10} {}\n", "frame", "points", "in image", "share",
             s.has_images ? "image" : "camera", "extras");
  for (const FrameSummary& f : s.frames) {
    if (!f.error.empty()) {
      fmt::print("{:<28} FAILED: {}\n", f.id, f.error);
      continue;
    }
    std::string extras;
    if (f.has_labels) extras += "labels ";
    if (f.has_ground_truth) extras += "depth/masks";
    fmt::print("{:<28} {:>9} {:>9} {:>6.1f}%  {:<10} {}\n", f.id, f.n_points, f.n_in_image,
               100.0 * f.fraction_in_image, fmt::format("{}x{}", f.width, f.height), extras);
  }
  if (s.frames.size() > s.n_failed)
    fmt::print("{:<28} {:>9.0f} {:>9} {:>6.1f}%\n", "mean", s.mean_points, "",
               100.0 * s.mean_fraction_in_image);
  fmt::print("\nwarnings: {}\n", s.warnings.empty() ? "none" : std::to_string(s.warnings.size()));
  for (const DatasetWarning& w : s.warnings) fmt::print("  {}: {}\n", w.file, w.message);
  if (s.n_failed > 0) {
    fmt::print("\n{} of {} frames read failed to load\n", s.n_failed, s.frames.size());
    return 1;
  }
  return 0;
}

CALIBENCH_COMMAND("inspect",
                  "Summarise a KITTI dataset: layout, frames, points per scan and the share of "
                  "points that project into the image with the ground-truth calibration",
                  [](CLI::App& sub) -> std::function<int()> {
                    auto o = std::make_shared<InspectOptions>();
                    sub.add_option("dataset", o->dataset,
                                   "Dataset folder (KITTI odometry sequence, raw day or drive, "
                                   "object split)")
                        ->required()
                        ->check(CLI::ExistingDirectory);
                    sub.add_option("--frames", o->frames,
                                   "Frames to read, evenly spaced; 0 reads every frame")
                        ->capture_default_str();
                    sub.add_flag("--no-images", o->no_images,
                                 "Do not decode the images (sizes come from the file headers)");
                    return [o] { return run_inspect(*o); };
                  });

}  // namespace
}  // namespace calibench::cli
