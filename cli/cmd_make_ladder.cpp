// calibench make-ladder CHECKPOINT [CHECKPOINT ...] --out FILE
// A ladder manifest over checkpoints trained one by one (e.g. a stage fine-tuned from the
// previous stage with `calibench train --init`), in the order inference runs them. Stage names
// and ranges come from each checkpoint's sidecar; the paths are written relative to FILE.
#if __has_include("calibench/learning/ladder.hpp")
#include <filesystem>

#include <fmt/format.h>

#include "calibench/learning/ladder.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct MakeLadderOptions {
  std::vector<std::string> checkpoints;
  std::string out;
};

}  // namespace

CALIBENCH_COMMAND(
    "make-ladder", "Write a ladder manifest over existing checkpoints (one per stage, in order)",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<MakeLadderOptions>();
      sub.add_option("checkpoints", o->checkpoints,
                     "Checkpoints (.pt with their .json sidecars), stage 1 first")
          ->required()
          ->check(CLI::ExistingFile);
      sub.add_option("--out", o->out, "Manifest to write, e.g. DIR/ladder.json")->required();
      return [o] {
        std::vector<std::filesystem::path> files(o->checkpoints.begin(), o->checkpoints.end());
        const learning::LadderManifest m = learning::assemble_ladder(files, o->out);
        for (const auto& s : m.stages) fmt::print("{}: {}\n", s.name, s.checkpoint.string());
        fmt::print("ladder manifest {} ({} {}, {} stages)\n", o->out, m.architecture, m.preset,
                   m.stages.size());
        return 0;
      };
    });

}  // namespace calibench::cli
#endif
