#pragma once
// Running a sweep: every (dataset, frame, method, range, protocol, varied value, trial) of a
// spec, in parallel, resumably, optionally as one shard of N; and merging shards.
//
// T_init of a trial is DecalibrationSampler(range, protocol, spec.seed).perturb(T_gt, index)
// with index = trial_sample_index(dataset, frame, range, trial): the method takes no part, so
// all methods see identical inputs (and so do all protocols and varied values, in the
// sampler's stream).
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "calibench/core/dataset.hpp"
#include "calibench/core/progress.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/summary.hpp"

namespace calibench::validate {

/// Shard K of N (1-based K).
struct Shard {
  int index = 1;
  int count = 1;
  bool whole() const { return count == 1; }
  std::string label() const;                    ///< "K/N"
  static Shard parse(const std::string& text);  ///< "K/N" with 1 <= K <= N
  /// Whether a trial key belongs to this shard (FNV-1a of the key mod N).
  bool contains(const std::string& key) const;
};

struct SweepSettings {
  /// Workers (parallel_for); 0 = OpenMP's default (OMP_NUM_THREADS, else all cores).
  int threads = 0;
  Shard shard;
  /// Test hook: stop after this many trials have been recorded in this run (0 = never), as if
  /// the process had been killed. The folder stays resumable.
  std::size_t abort_after_trials = 0;
  const std::atomic<bool>* cancel = nullptr;  ///< optional; true stops the sweep cleanly
};

struct SweepResult {
  std::size_t n_expected = 0;  ///< trials in this shard
  std::size_t n_skipped = 0;   ///< already in records.jsonl from an earlier run
  std::size_t n_run = 0;       ///< run now
  std::size_t n_failed = 0;    ///< of those run now, ok == false
  bool complete = false;       ///< every expected trial is recorded
  bool aborted = false;        ///< stopped by abort_after_trials or cancel
  fs::path records_path, summary_path;
};

/// Opens a dataset by path. The default is calibench::open_dataset; tests may substitute
/// in-memory datasets.
using DatasetOpener = std::function<std::unique_ptr<Dataset>(const fs::path&)>;

/// Index of a trial in the sampler's stream: a hash of (dataset, frame, range, trial).
std::uint64_t trial_sample_index(const std::string& dataset, const std::string& frame,
                                 const std::string& range, int trial);
/// Seed passed to the method in Context::seed: a hash of the whole key and spec seed.
std::uint64_t trial_method_seed(std::uint64_t spec_seed, const std::string& key);

/// Runs (or resumes) a sweep into `out_dir`. Checks the spec first (check_sweep_spec); a
/// folder holding a different spec or shard is a ConfigError. Writes manifest.json at the
/// start and end, appends each trial to records.jsonl as it finishes, and writes summary.json
/// (over every record in the folder) at the end.
SweepResult run_sweep(SweepSpec spec, const fs::path& out_dir, const SweepSettings& settings = {},
                      const ProgressCallback& progress = {}, const DatasetOpener& opener = {});

/// check_sweep_spec with a custom opener.
void check_sweep_spec(SweepSpec& spec, const DatasetOpener& opener);

struct MergeResult {
  std::size_t n_records = 0;
  std::size_t n_expected = 0;
  bool complete = false;
};

struct MergeSettings {
  /// Shards the set must hold (0: the N of the shards' own K/N). Given, a set of another N
  /// is refused.
  int expected_shards = 0;
  /// Merge what is there (MergeResult::complete false) instead of refusing an incomplete set.
  bool allow_incomplete = false;
};

/// Combines shard folders (same spec) into `out_dir`: records sorted by key, one manifest
/// (shard null), one summary. Conflicting duplicate keys are a DataError. An incomplete set
/// (a folder without manifest.json, a shard index no folder holds, a shard whose run stopped
/// early) is a ConfigError naming every such shard, unless settings.allow_incomplete.
MergeResult merge_sweeps(const std::vector<fs::path>& shard_dirs, const fs::path& out_dir,
                         const MergeSettings& settings = {});

}  // namespace calibench::validate
