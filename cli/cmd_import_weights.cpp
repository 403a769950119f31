// calibench import-weights --method lccnet FILE [FILE ...] --out DIR [--preset paper]
//   [--ranges "20,1.5;10,1.0;..."] [--force]
// Published weights (the authors' torch.save files, either format) into calibench checkpoints
// and a ladder manifest: DIR/stageK_*.pt (+ .json sidecars) and DIR/ladder.json, which a sweep
// spec or `calibench calibrate` takes as the method's weights.
#if __has_include("calibench/learning/import.hpp")
#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/learning/import.hpp"
#include "calibench/methods/builtin.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct ImportOptions {
  std::string method, preset = "paper", ranges, out;
  std::vector<std::string> files;
  bool force = false;
};

}  // namespace

CALIBENCH_COMMAND(
    "import-weights",
    "Turn published weights (e.g. LCCNet's kitti_iter1..5.tar) into calibench checkpoints",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<ImportOptions>();
      sub.add_option("--method", o->method, "Learned architecture with a published layout: lccnet")
          ->required();
      sub.add_option("files", o->files,
                     "The authors' files, one per ladder stage, in the order inference runs them")
          ->required();
      sub.add_option("--out", o->out, "Output folder (stageK_*.pt, their .json, ladder.json)")
          ->required();
      sub.add_option("--preset", o->preset, "The published network's size preset")
          ->capture_default_str();
      sub.add_option("--ranges", o->ranges,
                     "The range each file was trained for, DEG,M separated by ';' (default: the "
                     "ladder 20,1.5;10,1.0;5,0.5;2,0.2;1,0.1, as many as there are files)");
      sub.add_flag("--force", o->force, "Write into an existing, non-empty output folder");
      return [o] {
        methods::register_builtin_methods();
        learning::ImportJob job;
        job.architecture = o->method;
        job.preset = o->preset;
        for (const auto& f : o->files) job.files.emplace_back(f);
        job.ranges = DecalibRange::parse_list(o->ranges);
        job.out_dir = o->out;
        job.force = o->force;
        const learning::ImportResult r = learning::import_official_weights(job);
        for (const auto& s : r.stages) {
          fmt::print("{} ({}{}): {} tensors loaded, {} unused keys ignored -> {}\n",
                     s.source.string(),
                     s.format == learning::TorchFileFormat::kLegacy ? "legacy torch.save"
                                                                    : "zip torch.save",
                     s.epoch ? fmt::format(", epoch {}", *s.epoch) : std::string(),
                     s.report.loaded.size(), s.report.ignored.size(), s.checkpoint.string());
        }
        fmt::print("ladder manifest {}\n", r.manifest.string());
        return 0;
      };
    });

}  // namespace calibench::cli
#endif
