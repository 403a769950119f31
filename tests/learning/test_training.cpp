// Tests of training with the test architectures (learning_fixtures.hpp): training samples as pure
// functions of seed, epoch and index, the batch loader, checkpoints, and the trainer's resume,
// schedule, weight decay and clipping.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/learning/learning.hpp"
#include "learning_fixtures.hpp"
#include "synthetic_scene.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::learning;

namespace {

std::shared_ptr<const Dataset> memory_dataset(std::uint64_t seed, std::size_t n,
                                              const std::string& name) {
  return std::make_shared<FrameListDataset>(synthetic::make_frames(seed, n, 4), name);
}

}  // namespace

TEST(TrainingData, SamplesArePureFunctionsOfSeedEpochIndexAndLabelsAreConsistent) {
  TrainingDataSettings s;
  s.range = DecalibRange::from_deg_m(10, 0.5);
  s.seed = 42;
  s.preprocess = test_preprocess();
  s.loss_points = 100;
  const CalibrationDataset data({memory_dataset(1, 3, "a"), memory_dataset(2, 2, "b")}, s);
  ASSERT_EQ(data.size(), 5u);
  const auto x = data.get(3, 7), y = data.get(3, 7), z = data.get(3, 8);
  EXPECT_TRUE(x.T_init.isApprox(y.T_init, 0));
  EXPECT_TRUE(torch::equal(x.rgb, y.rgb));
  EXPECT_FALSE(x.T_init.isApprox(z.T_init, 1e-6));
  // The decalibration is the core sampler's, seeded with mix_seed(seed, epoch).
  const DecalibrationSampler sampler(s.range, s.protocol, mix_seed(42, 7));
  EXPECT_TRUE(x.T_init.isApprox(sampler.perturb(x.T_gt, 3), 1e-12));
  // The label is T_corr = T_gt T_init^-1, so T_corr * T_init = T_gt.
  const SE3 T_corr = correction_to_se3(x.translation, x.rotation);
  EXPECT_LT(rotation_distance((T_corr * x.T_init).rotation(), x.T_gt.rotation()), 1e-6);
  EXPECT_LT(((T_corr * x.T_init).translation() - x.T_gt.translation()).norm(), 1e-6);
  // Loss points are T_init * p, so the GT correction moves them to T_gt * p, in front.
  ASSERT_EQ(x.points.size(0), 100);
  const auto moved = transform_points(x.translation, x.rotation, x.points);
  EXPECT_GT(moved.select(1, 2).min().item<float>(), 0.5f);
  EXPECT_GT(x.n_lidar_pixels, 50u);
  // Sample 3 comes from the second dataset (frame 0 of seed 2): its image is that frame's, not
  // the first dataset's frame 0 or the second's frame 1.
  // (Colour jitter off, so the image tensor is the frame's own.)
  TrainingDataSettings plain_settings = s;
  plain_settings.augment = false;
  const CalibrationDataset plain({memory_dataset(1, 3, "a"), memory_dataset(2, 2, "b")},
                                 plain_settings);
  const torch::Tensor rgb3 = plain.get(3, 7).rgb;
  const Frame f = synthetic::make_frame(2, 0, 4);
  EXPECT_TRUE(torch::equal(rgb3, prepare_rgb(f.image, s.preprocess)));
  EXPECT_FALSE(torch::equal(rgb3, prepare_rgb(synthetic::make_frame(1, 0, 4).image, s.preprocess)));
  EXPECT_FALSE(torch::equal(rgb3, prepare_rgb(synthetic::make_frame(2, 1, 4).image, s.preprocess)));
  EXPECT_EQ(data.describe().size(), 2u);
}

TEST(TrainingData, LoaderOrderIsDeterministicAndCoversEveryIndex) {
  TrainingDataSettings s;
  s.range = DecalibRange::from_deg_m(5, 0.2);
  s.preprocess = test_preprocess();
  const CalibrationDataset data({memory_dataset(3, 7, "c")}, s);
  auto collect = [&](int workers, std::size_t queue) {
    LoaderSettings ls;
    ls.batch_size = 3;
    ls.workers = workers;
    ls.queue_batches = queue;
    BatchLoader loader(data, ls, 4);
    EXPECT_EQ(loader.batches(), 3u);
    std::vector<std::size_t> order;
    std::vector<std::size_t> sizes;
    while (auto b = loader.next()) {
      sizes.push_back(b->size());
      EXPECT_EQ(b->rgb.size(0), static_cast<int64_t>(b->size()));
      for (auto i : b->indices) order.push_back(i);
    }
    EXPECT_EQ(sizes.back(), 1u);
    return order;
  };
  const auto a = collect(1, 1), b = collect(3, 2);
  EXPECT_EQ(a, b);
  auto sorted = a;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, (std::vector<std::size_t>{0, 1, 2, 3, 4, 5, 6}));
}

TEST(TrainingData, LoaderRethrowsWorkerErrors) {
  class Broken : public FrameListDataset {
   public:
    using FrameListDataset::FrameListDataset;
    Frame load(std::size_t index, const LoadOptions& o) const override {
      if (index == 2) throw DataError("broken/000002.bin", "truncated scan");
      return FrameListDataset::load(index, o);
    }
  };
  TrainingDataSettings s;
  s.range = DecalibRange::from_deg_m(5, 0.2);
  s.preprocess = test_preprocess();
  const CalibrationDataset data({std::make_shared<Broken>(synthetic::make_frames(4, 4, 4), "x")},
                                s);
  LoaderSettings ls;
  ls.batch_size = 1;
  ls.shuffle = false;
  BatchLoader loader(data, ls, 0);
  EXPECT_THROW(
      {
        while (loader.next()) {
        }
      },
      DataError);
}

TEST(Checkpoint, SaveLoadRoundTripAndMismatchRefused) {
  register_test_architectures();
  const fs::path dir = temp_dir("ckpt");
  torch::manual_seed(3);
  auto net = std::make_shared<TestNet>("tiny");
  CheckpointMeta meta;
  meta.architecture = "test-net";
  meta.preset = "tiny";
  meta.input_width = 64;
  meta.input_height = 32;
  meta.range = DecalibRange::from_deg_m(10, 1.0);
  meta.seed = 9;
  meta.epochs_planned = 3;
  meta.epochs_done = 2;
  meta.final_errors.rot_deg_median = 1.25;
  meta.training_data = {"memory"};
  const fs::path file = dir / "w.pt";
  save_checkpoint(file, *net, meta);
  ASSERT_TRUE(fs::exists(file));
  ASSERT_TRUE(fs::exists(metadata_path(file)));

  const LoadedNetwork loaded = load_network(file, torch::kCPU, "test-net", "tiny");
  EXPECT_EQ(loaded.meta.epochs_done, 2);
  EXPECT_EQ(loaded.meta.seed, 9u);
  EXPECT_DOUBLE_EQ(loaded.meta.final_errors.rot_deg_median, 1.25);
  EXPECT_EQ(loaded.meta.range.label(), meta.range.label());
  auto a = module_state(*net), b = module_state(*loaded.net);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::equal(a[i].second, b[i].second));

  // A different preset, architecture or input size is refused with the field named.
  TestNet other("tiny2");
  try {
    load_checkpoint(file, other, 64, 32);
    FAIL() << "preset mismatch accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("preset"), std::string::npos) << e.what();
  }
  ConstNet c;
  EXPECT_THROW(load_checkpoint(file, c, 64, 32), DataError);
  try {
    load_checkpoint(file, *net, 128, 64);
    FAIL() << "input size mismatch accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("input size"), std::string::npos) << e.what();
  }
  EXPECT_THROW(load_network(file, torch::kCPU, "lccnet"), DataError);
  // A broken sidecar names the file.
  write_file_atomic(metadata_path(file), "{\"format\": 1}");
  try {
    read_checkpoint_meta(file);
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("w.pt.json"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

namespace {

// The trainer tests' job: the test architecture at its tiny preset on six in-memory samples,
// batches of 3, on the CPU.
TrainJob tiny_job() {
  TrainJob job;
  job.architecture = "test-net";
  job.preset = "tiny";
  job.train = {memory_dataset(5, 6, "train")};
  job.range = DecalibRange::from_deg_m(10, 0.5);
  job.settings.batch_size = 3;
  job.settings.device = "cpu";
  job.settings.loss_points = 64;
  return job;
}

}  // namespace

TEST(Trainer, ResumeContinuesExactly) {
  register_test_architectures();
  const fs::path dir = temp_dir("resume");
  torch::set_num_threads(1);
  TrainJob job = tiny_job();
  job.val = {memory_dataset(6, 3, "val")};
  job.settings.epochs = 3;
  job.settings.workers = 2;
  job.settings.milestones = {1};
  job.out = dir / "straight.pt";
  std::size_t progress_calls = 0;
  TrainCallbacks cb;
  cb.progress = [&](std::size_t done, std::size_t total, const std::string& what) {
    ++progress_calls;
    EXPECT_LE(done, total);
    EXPECT_NE(what.find("loss"), std::string::npos);
  };
  const TrainResult straight = train_network(job, cb);
  EXPECT_EQ(straight.epochs.size(), 3u);
  EXPECT_EQ(progress_calls, 6u);
  EXPECT_NEAR(straight.epochs[1].learning_rate, 3e-4 * 0.5, 1e-12);

  TrainJob part = job;
  part.out = dir / "resumed.pt";
  part.settings.epochs = 1;
  train_network(part, {});
  part.settings.epochs = 3;
  part.resume = true;
  const TrainResult resumed = train_network(part, {});
  EXPECT_EQ(resumed.start_epoch, 1);
  EXPECT_EQ(resumed.epochs.size(), 2u);
  const auto a = load_network(straight.checkpoint, torch::kCPU);
  const auto b = load_network(resumed.checkpoint, torch::kCPU);
  auto sa = module_state(*a.net), sb = module_state(*b.net);
  for (std::size_t i = 0; i < sa.size(); ++i) {
    EXPECT_TRUE(torch::allclose(sa[i].second, sb[i].second, 0, 1e-7)) << sa[i].first;
  }
  EXPECT_DOUBLE_EQ(straight.meta.final_errors.rot_deg_mean, resumed.meta.final_errors.rot_deg_mean);
  EXPECT_EQ(b.meta.epochs_done, 3);
  // The CSV has one row per epoch plus the header.
  std::ifstream csv(resumed.checkpoint.string() + ".csv");
  int lines = 0;
  for (std::string l; std::getline(csv, l);) ++lines;
  EXPECT_EQ(lines, 4);

  // A kill between the files of one epoch's save. FILE.optim is written first and is what a
  // resume continues from: (a) killed after FILE.optim of epoch 2, before FILE and FILE.json
  // (they still hold epoch 1) and with a row cut short in the CSV; (b) killed after the CSV
  // row of epoch 2, before any state file. Both resume to the uninterrupted weights.
  const auto copy_set = [](const fs::path& from, const fs::path& to) {
    for (const char* ext : {"", ".json", ".optim", ".csv"}) {
      fs::copy_file(from.string() + ext, to.string() + ext, fs::copy_options::overwrite_existing);
    }
  };
  TrainJob killed = job;
  killed.out = dir / "killed.pt";
  killed.settings.epochs = 1;
  train_network(killed, {});
  copy_set(killed.out, dir / "epoch1.pt");
  killed.resume = true;
  killed.settings.epochs = 2;
  train_network(killed, {});
  copy_set(killed.out, dir / "epoch2.pt");
  for (int kase = 0; kase < 2; ++kase) {
    SCOPED_TRACE(kase == 0 ? "killed before FILE and FILE.json" : "killed before FILE.optim");
    copy_set(dir / "epoch2.pt", killed.out);
    for (const char* ext : kase == 0 ? std::vector<const char*>{"", ".json"}
                                     : std::vector<const char*>{"", ".json", ".optim"}) {
      fs::copy_file((dir / "epoch1.pt").string() + ext, killed.out.string() + ext,
                    fs::copy_options::overwrite_existing);
    }
    if (kase == 0) {
      std::ofstream(killed.out.string() + ".csv", std::ios::app) << "1";
    }
    killed.settings.epochs = 3;
    const TrainResult r = train_network(killed, {});
    EXPECT_EQ(r.start_epoch, kase == 0 ? 2 : 1);
    const auto k = load_network(killed.out, torch::kCPU);
    EXPECT_EQ(k.meta.epochs_done, 3);
    auto sk = module_state(*k.net);
    ASSERT_EQ(sk.size(), sa.size());
    for (std::size_t i = 0; i < sa.size(); ++i) {
      EXPECT_TRUE(torch::allclose(sa[i].second, sk[i].second, 0, 1e-7)) << sa[i].first;
    }
    std::ifstream rows(killed.out.string() + ".csv");
    std::vector<int> epochs;
    std::string row;
    std::getline(rows, row);
    while (std::getline(rows, row)) epochs.push_back(std::atoi(row.c_str()));
    EXPECT_EQ(epochs, (std::vector<int>{1, 2, 3}));
  }

  // Resuming a finished run does nothing; resuming with another range is refused.
  EXPECT_TRUE(train_network(part, {}).already_complete);
  part.range = DecalibRange::from_deg_m(5, 0.5);
  EXPECT_THROW(train_network(part, {}), ConfigError);
  fs::remove_all(dir);
}

// A resume that plans another number of epochs says so, and what it does to the schedule.
TEST(Trainer, ResumeUnderAnotherPlanSaysWhatTheScheduleDoes) {
  register_test_architectures();
  const fs::path dir = temp_dir("replan");
  torch::set_num_threads(1);
  TrainJob job = tiny_job();
  job.settings.milestones = {1};
  std::vector<std::string> notices;
  TrainCallbacks tell;
  tell.notice = [&](const std::string& text) { notices.push_back(text); };
  const auto one_then_three = [&](LrSchedule schedule, const std::string& name) {
    TrainJob part = job;
    part.out = dir / (name + ".pt");
    part.settings.schedule = schedule;
    part.settings.epochs = 1;
    train_network(part, tell);
    part.settings.epochs = 3;
    part.resume = true;
    train_network(part, tell);
  };
  // The step schedule does not move.
  one_then_three(LrSchedule::kStep, "step");
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_NE(notices[0].find("planned for 1 epochs, this run plans 3"), std::string::npos)
      << notices[0];
  EXPECT_NE(notices[0].find("step schedule does not depend"), std::string::npos) << notices[0];
  // Under cosine the next epoch's learning rate moves with the plan (a warm restart when it
  // grows), and the notice gives both values: epoch 2 of 3 runs at lr_min + (lr - lr_min) / 2
  // = 1.505e-4, printed to 3 digits as 0.00015 (its double lies just below 1.505e-4).
  notices.clear();
  one_then_three(LrSchedule::kCosine, "cosine");
  ASSERT_EQ(notices.size(), 1u);
  EXPECT_NE(notices[0].find("cosine schedule now spans 3 epochs, so epoch 2 runs at 0.00015 "
                            "instead of 0.0003"),
            std::string::npos)
      << notices[0];
  fs::remove_all(dir);
}

TEST(Trainer, ScheduleWeightDecayAndClippingReachTheOptimizer) {
  register_test_architectures();
  const fs::path dir = temp_dir("optim");
  torch::set_num_threads(1);
  TrainJob job = tiny_job();
  job.settings.workers = 1;
  job.settings.augment = false;
  // Cosine: lr at epoch e of E is min + (lr - min) (1 + cos(pi e / (E - 1))) / 2.
  job.settings.epochs = 3;
  job.settings.learning_rate = 1e-3;
  job.settings.min_learning_rate = 1e-5;
  job.settings.schedule = LrSchedule::kCosine;
  job.out = dir / "cosine.pt";
  const TrainResult cosine = train_network(job, {});
  ASSERT_EQ(cosine.epochs.size(), 3u);
  EXPECT_NEAR(cosine.epochs[0].learning_rate, 1e-3, 1e-12);
  EXPECT_NEAR(cosine.epochs[1].learning_rate, 1e-5 + 0.5 * (1e-3 - 1e-5), 1e-12);
  EXPECT_NEAR(cosine.epochs[2].learning_rate, 1e-5, 1e-12);

  // One epoch each from the same initial weights (same seed): lr 1e-12 keeps them (Adam's
  // steps are about lr, and lr must be positive); a gradient
  // clipped to 1e-12 moves Adam's steps far below eps; weight decay changes the result.
  job.settings.epochs = 1;
  job.settings.schedule = LrSchedule::kConstant;
  auto weights_after = [&](double lr, double clip, double decay, const std::string& name) {
    TrainJob j = job;
    j.settings.learning_rate = lr;
    j.settings.grad_clip_norm = clip;
    j.settings.weight_decay = decay;
    j.out = dir / name;
    train_network(j, {});
    return module_state(*load_network(j.out, torch::kCPU).net);
  };
  const StateDict initial = weights_after(1e-12, 2.0, 0.0, "initial.pt");
  const StateDict clipped = weights_after(1e-2, 1e-12, 0.0, "clipped.pt");
  const StateDict plain = weights_after(1e-2, 2.0, 0.0, "plain.pt");
  const StateDict decayed = weights_after(1e-2, 2.0, 10.0, "decayed.pt");
  auto max_change = [](const StateDict& a, const StateDict& b) {
    double m = 0.0;
    for (std::size_t k = 0; k < a.size(); ++k) {
      m = std::max(m, (a[k].second - b[k].second).abs().max().item<double>());
    }
    return m;
  };
  EXPECT_LT(max_change(initial, clipped), 1e-4);
  EXPECT_GT(max_change(initial, plain), 1e-3);
  EXPECT_GT(max_change(plain, decayed), 1e-4);
  fs::remove_all(dir);
}

