// Tests of the methods as the validator creates them: the built-in learned methods through the
// registry, and the identity and perturbed-oracle reference methods.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "../learning/checkpoint_round_trip.hpp"
#include "calibench/core/error.hpp"
#include "calibench/methods/builtin.hpp"
#include "calibench/methods/method.hpp"
#include "calibench/methods/reference.hpp"
#include "calibench/validate/metrics.hpp"
#include "validate_fixtures.hpp"

namespace calibench::validate {
namespace {

// --- reference methods -----------------------------------------------------------------

TEST(BuiltinMethods, TheFourMethodsComeThroughTheValidatorsRegistry) {
  // The path the CLI and the validator take: register_builtin_methods, then a method entry
  // with its settings. Each learned method loads a checkpoint written here (an untrained tiny
  // network of its architecture, saved and checked by the round-trip helper).
  methods::register_builtin_methods();
  auto& reg = methods::MethodRegistry::instance();
  ASSERT_TRUE(reg.has("calib-anything"));
  const fs::path dir = temp_dir("builtin");
  for (const std::string name : {"lccnet", "regnet", "calibnet"}) {
    ASSERT_TRUE(reg.has(name)) << name;
    const fs::path file = dir / (name + ".pt");
    test_support::expect_checkpoint_round_trip(name, "tiny", file);
    YAML::Node settings;
    settings["weights"] = file.string();
    settings["device"] = "cpu";
    const auto method = reg.create(name, settings);
    EXPECT_EQ(method->name(), name);
    // A checkpoint of another architecture is refused.
    const fs::path other = dir / (name == "regnet" ? "calibnet.pt" : "regnet.pt");
    if (fs::exists(other)) {
      settings["weights"] = other.string();
      EXPECT_ANY_THROW(reg.create(name, settings)) << name;
    }
  }
  fs::remove_all(dir);
}

TEST(ReferenceMethods, RejectUnknownKeysAndReturnWhatTheyPromise) {
  methods::register_builtin_methods();
  auto& reg = methods::MethodRegistry::instance();
  ASSERT_TRUE(reg.has("identity"));
  ASSERT_TRUE(reg.has("perturbed-oracle"));
  EXPECT_THROW(reg.create("identity", YAML::Load("{foo: 1}")), ConfigError);
  EXPECT_THROW(reg.create("perturbed-oracle", YAML::Load("{rotation: 1}")), ConfigError);
  EXPECT_THROW(reg.create("perturbed-oracle",
                          YAML::Load("{rotation_deg: {distribution: uniform, sigma: 1}}")),
               ConfigError);
  EXPECT_THROW(reg.create("perturbed-oracle", YAML::Load("{rotation_deg: {distribution: cauchy}}")),
               ConfigError);
  MemoryDataset ds("mem://x", 1, 3);
  const Frame f = ds.load(0, {});
  const SE3 T_init = make_transform(Vec3(0.1, 0, 0), Vec3(0, 0.2, 0)) * f.T_cam_lidar;
  auto id = reg.create("identity");
  EXPECT_TRUE(methods::run_method(*id, f, T_init, {}).T_est.isApprox(T_init));
  auto oracle =
      reg.create("perturbed-oracle",
                 YAML::Load("{rotation_deg: {distribution: fixed, value: 1.5}, translation_cm: "
                            "{distribution: fixed, value: 4}}"));
  methods::Context ctx;
  ctx.seed = 99;
  const methods::Estimate est = methods::run_method(*oracle, f, T_init, ctx);
  const PoseErrors e = pose_errors(est.T_est, f.T_cam_lidar);
  EXPECT_NEAR(e.rotation_deg, 1.5, 1e-9);
  EXPECT_NEAR(e.translation_cm, 4.0, 1e-9);
  // Deterministic in the seed, different across seeds.
  EXPECT_TRUE(methods::run_method(*oracle, f, T_init, ctx).T_est.isApprox(est.T_est));
  ctx.seed = 100;
  EXPECT_FALSE(methods::run_method(*oracle, f, T_init, ctx).T_est.isApprox(est.T_est));
  // Settings round-trip through the factory.
  auto again = reg.create("perturbed-oracle", oracle->settings());
  EXPECT_EQ(YAML::Dump(again->settings()), YAML::Dump(oracle->settings()));
}

}  // namespace
}  // namespace calibench::validate
