// calibench export-weights WEIGHTS --out DIR [--precision fp16] [--register METHOD --info FILE]
// A trained ladder (or one checkpoint) copied into DIR with its weights stored in fp16 (half the
// size; loaded back into fp32) or fp32. With --register, DIR's parent becomes a reference
// weights folder: its manifest.json lists the ladder's files with their sha256 and the JSON
// object in --info (commands, seeds, figures), as weights/ holds them (learning/reference.hpp).
#if __has_include("calibench/learning/reference.hpp")
#include <filesystem>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/learning/ladder.hpp"
#include "calibench/learning/reference.hpp"
#include "calibench/methods/builtin.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct ExportWeightsOptions {
  std::string weights;
  std::string out;
  std::string precision = "fp16";
  std::string register_method;
  std::string info;
};

}  // namespace

CALIBENCH_COMMAND(
    "export-weights",
    "Copy a trained ladder or checkpoint with its weights in fp16 or fp32 (and register it as "
    "reference weights)",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<ExportWeightsOptions>();
      sub.add_option("weights", o->weights, "A ladder manifest (ladder.json) or a checkpoint")
          ->required()
          ->check(CLI::ExistingFile);
      sub.add_option("--out", o->out, "Output folder (stageK_*.pt, sidecars, ladder.json)")
          ->required();
      sub.add_option("--precision", o->precision, "fp16 or fp32")
          ->capture_default_str()
          ->check(CLI::IsMember({"fp16", "fp32"}));
      sub.add_option("--register", o->register_method,
                     "List the exported ladder in OUT/../manifest.json as METHOD's reference "
                     "weights (OUT must be FOLDER/METHOD)");
      sub.add_option("--info", o->info,
                     "JSON object file stored with the entry: commands, seeds, figures")
          ->check(CLI::ExistingFile);
      return [o] {
        namespace fs = std::filesystem;
        methods::register_builtin_methods();
        const fs::path out = fs::absolute(o->out).lexically_normal();
        if (!o->register_method.empty() && out.filename() != o->register_method) {
          throw ConfigError(fmt::format("export-weights: --register {} needs --out FOLDER/{}, "
                                        "not {}",
                                        o->register_method, o->register_method, out.string()));
        }
        const fs::path manifest = learning::export_ladder(o->weights, o->precision, out);
        const learning::LadderManifest m = learning::LadderManifest::read(manifest);
        std::uintmax_t bytes = 0;
        for (const auto& s : m.stages) {
          const fs::path f = out / s.checkpoint;
          bytes += fs::file_size(f);
          fmt::print("{}: {} ({:.1f} MB)\n", s.name, f.string(), fs::file_size(f) / 1e6);
        }
        fmt::print("ladder {} ({} {}, {} stages, {}, {:.1f} MB of weights)\n", manifest.string(),
                   m.architecture, m.preset, m.stages.size(), o->precision, bytes / 1e6);
        if (!o->register_method.empty()) {
          const std::string info = o->info.empty() ? std::string("{}") : read_file(o->info);
          learning::register_reference_ladder(out.parent_path(), o->register_method, info);
          fmt::print("registered in {}\n", (out.parent_path() / "manifest.json").string());
        }
        return 0;
      };
    });

}  // namespace calibench::cli
#endif
