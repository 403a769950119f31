// calibench merge SHARD_DIR... --out DIR [--expect-shards N] [--allow-incomplete]: combine
// sweep shards into one results folder. An incomplete set is refused, naming each missing or
// unfinished shard.
#include <memory>

#include <fmt/format.h>

#include "calibench/validate/sweep.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct MergeOptions {
  std::vector<std::string> shards;
  std::string out;
  validate::MergeSettings settings;
};

int run_merge(const MergeOptions& o) {
  std::vector<std::filesystem::path> dirs(o.shards.begin(), o.shards.end());
  const validate::MergeResult r = validate::merge_sweeps(dirs, o.out, o.settings);
  fmt::print("merged {} records of {} expected into {}{}\n", r.n_records, r.n_expected, o.out,
             r.complete ? "" : " (incomplete: shards missing or unfinished)");
  return r.complete ? 0 : 1;
}

CALIBENCH_COMMAND("merge", "Merge sweep shards (--shard K/N runs) into one results folder",
                  [](CLI::App& sub) -> std::function<int()> {
                    auto o = std::make_shared<MergeOptions>();
                    // No existence check here: a shard folder that was never created is named by
                    // the merge.
                    sub.add_option("shards", o->shards, "Shard results folders")->required();
                    sub.add_option("--out", o->out, "Merged results folder")->required();
                    sub.add_option(
                           "--expect-shards", o->settings.expected_shards,
                           "Number of shards the set must hold (default: the N of their K/N)")
                        ->check(CLI::PositiveNumber);
                    sub.add_flag("--allow-incomplete", o->settings.allow_incomplete,
                                 "Merge an incomplete set (exit status 1) instead of refusing it");
                    return [o] { return run_merge(*o); };
                  });

}  // namespace
}  // namespace calibench::cli
