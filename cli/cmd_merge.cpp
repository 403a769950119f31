// calibench merge SHARD_DIR... --out DIR: combine sweep shards into one results folder.
#include <memory>

#include <fmt/format.h>

#include "calibench/validate/sweep.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct MergeOptions {
  std::vector<std::string> shards;
  std::string out;
};

int run_merge(const MergeOptions& o) {
  std::vector<std::filesystem::path> dirs(o.shards.begin(), o.shards.end());
  const validate::MergeResult r = validate::merge_sweeps(dirs, o.out);
  fmt::print("merged {} records of {} expected into {}{}\n", r.n_records, r.n_expected, o.out,
             r.complete ? "" : " (incomplete: shards missing or unfinished)");
  return r.complete ? 0 : 1;
}

CALIBENCH_COMMAND("merge", "Merge sweep shards (--shard K/N runs) into one results folder",
                  [](CLI::App& sub) -> std::function<int()> {
                    auto o = std::make_shared<MergeOptions>();
                    sub.add_option("shards", o->shards, "Shard results folders")
                        ->required()
                        ->check(CLI::ExistingDirectory);
                    sub.add_option("--out", o->out, "Merged results folder")->required();
                    return [o] { return run_merge(*o); };
                  });

}  // namespace
}  // namespace calibench::cli
