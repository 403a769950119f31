// Merging the shards of a sweep into one folder (sweep.hpp: merge_sweeps).
#include <algorithm>
#include <map>
#include <set>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/validate/sweep.hpp"

namespace calibench::validate {

MergeResult merge_sweeps(const std::vector<fs::path>& shard_dirs_in, const fs::path& out_dir,
                        const MergeSettings& settings) {
  if (shard_dirs_in.empty()) throw ConfigError("merge: no shard folders given");
  // What makes the set incomplete, each naming the shard: folders never started, shard
  // indices no folder holds, shards whose run stopped early.
  std::vector<std::string> problems;
  std::vector<fs::path> shard_dirs;
  std::vector<Manifest> manifests;
  for (const auto& d : shard_dirs_in) {
    if (!fs::exists(d / "manifest.json")) {
      problems.push_back(fmt::format("{} holds no shard (no manifest.json: never started)",
                                     d.string()));
      continue;
    }
    shard_dirs.push_back(d);
    manifests.push_back(read_manifest(d));
  }
  if (manifests.empty())
    throw ConfigError(fmt::format("merge: no shard to merge: {}", fmt::join(problems, "; ")));
  const Manifest& first = manifests.front();
  std::set<std::string> shards;
  int count = 0;
  for (std::size_t i = 0; i < manifests.size(); ++i) {
    const Manifest& m = manifests[i];
    if (m.spec != first.spec)
      throw ConfigError(fmt::format("merge: {} holds a different spec than {}",
                                    shard_dirs[i].string(), shard_dirs[0].string()));
    const Shard s = Shard::parse(m.shard.value_or("1/1"));
    if (count == 0) count = s.count;
    if (s.count != count)
      throw ConfigError(fmt::format("merge: {} is shard {}, but the others are of {}",
                                    shard_dirs[i].string(), s.label(), count));
    if (!shards.insert(s.label()).second)
      throw ConfigError(fmt::format("merge: shard {} is given twice", s.label()));
  }
  if (settings.expected_shards > 0 && count != settings.expected_shards)
    throw ConfigError(fmt::format("merge: {} is shard {} of {}, but {} shards were expected",
                                  shard_dirs[0].string(), first.shard.value_or("1/1"), count,
                                  settings.expected_shards));
  for (int k = 1; k <= count; ++k)
    if (!shards.count(Shard{k, count}.label()))
      problems.push_back(fmt::format("shard {}/{} is missing", k, count));
  for (std::size_t i = 0; i < manifests.size(); ++i)
    if (!manifests[i].complete)
      problems.push_back(fmt::format("shard {} ({}) is unfinished: {} of {} trials recorded",
                                     manifests[i].shard.value_or("1/1"), shard_dirs[i].string(),
                                     read_records(shard_dirs[i], true).size(),
                                     manifests[i].n_trials_expected));
  if (!problems.empty() && !settings.allow_incomplete)
    throw ConfigError(fmt::format(
        "merge: refusing an incomplete set of {} shards: {}. Run the missing shards again (each "
        "resumes where it stopped), then merge",
        count, fmt::join(problems, "; ")));
  std::map<std::string, TrialRecord> merged;
  std::map<std::string, std::string> source;
  for (std::size_t i = 0; i < shard_dirs.size(); ++i)
    for (auto& r : read_records(shard_dirs[i])) {
      const std::string key = r.key;
      auto [it, inserted] = merged.emplace(key, std::move(r));
      if (!inserted)
        throw DataError(shard_dirs[i].string(),
                        fmt::format("key '{}' is also in {}", key, source[key]));
      source[key] = shard_dirs[i].string();
    }

  Manifest out = first;
  out.shard.reset();
  out.n_trials_expected = 0;
  bool all_complete = true;
  std::set<std::string> machines;
  for (const auto& m : manifests) {
    out.n_trials_expected += m.n_trials_expected;
    all_complete = all_complete && m.complete;
    if (m.started_utc < out.started_utc) out.started_utc = m.started_utc;
    machines.insert(m.machine);
  }
  out.machine.clear();
  for (const auto& m : machines) out.machine += (out.machine.empty() ? "" : "; ") + m;
  out.complete = all_complete && static_cast<int>(manifests.size()) == count;
  out.finished_utc.reset();
  if (out.complete) {
    std::string latest;
    for (const auto& m : manifests) latest = std::max(latest, m.finished_utc.value_or(""));
    out.finished_utc = latest;
  }
  if (!out.complete) out.n_trials_expected = std::max(out.n_trials_expected, merged.size());
  {
    std::vector<TrialRecord> all;
    for (const auto& [key, r] : merged) all.push_back(r);
    out.method_provenance = gather_method_provenance(all);
  }

  fs::create_directories(out_dir);
  std::string text;
  for (const auto& [key, r] : merged) text += to_json(r).dump() + "\n";
  write_file_atomic(out_dir / "records.jsonl", text);
  write_manifest(out_dir, out);
  write_summary(out_dir, summarize_folder(out_dir));
  MergeResult result;
  result.n_records = merged.size();
  result.n_expected = out.n_trials_expected;
  result.complete = out.complete;
  return result;
}

}  // namespace calibench::validate
