// Domain randomisation in `generate` (issue #27): deterministic under its seed, recorded in the
// manifest, draws inside their stated ranges; the settings patch and the `kitti` preset.
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "calibench/core/error.hpp"
#include "calibench/render/generate.hpp"
#include "calibench/scenes/scene_file.hpp"

namespace calibench::render {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  return fs::temp_directory_path() /
         ("calibench-test-randomize-" + std::to_string(::getpid()) + "-" + name);
}

std::string bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

GenerateSettings randomized(const fs::path& dir, std::uint64_t seed, bool per_frame) {
  GenerateSettings s = generate_preset("fixture");
  s.out_dir = dir;
  s.frames = 2;
  s.seed = seed;
  s.force = true;
  s.randomization.enabled = true;
  s.randomization.per_frame = per_frame;
  return s;
}

/// `patch` on `base` is refused with a ConfigError that names one of `keys`.
void expect_patch_refused(const GenerateSettings& base, const char* patch,
                          const std::vector<std::string>& keys) {
  try {
    GenerateSettings s = apply_settings_patch(base, nlohmann::json::parse(patch), "patch.json");
    s.validate();
    ADD_FAILURE() << "accepted " << patch;
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    EXPECT_TRUE(
        std::any_of(keys.begin(), keys.end(),
                    [&](const std::string& k) { return what.find(k) != std::string::npos; }))
        << patch << ": " << what;
  }
}

TEST(DomainRandomization, DeterministicUnderItsSeedAndRecordedInTheManifest) {
  const fs::path a = temp_dir("a"), b = temp_dir("b"), c = temp_dir("c");
  GenerateSettings sa = randomized(a, 11, true);
  sa.threads = 2;
  GenerateSettings sb = randomized(b, 11, true);
  sb.threads = 1;  // the files do not depend on the thread count
  generate_sequence(sa);
  generate_sequence(sb);
  generate_sequence(randomized(c, 12, true));
  for (const char* f : {"image_2/000000.png", "image_2/000001.png", "velodyne/000000.bin",
                        "velodyne/000001.bin", "calib.txt"}) {
    EXPECT_TRUE(bytes(a / f) == bytes(b / f)) << f << ": same seed, same bytes";
  }
  for (const char* f : {"image_2/000000.png", "velodyne/000001.bin"})
    EXPECT_FALSE(bytes(a / f) == bytes(c / f)) << f << ": another seed draws another domain";

  const nlohmann::json m = read_manifest(a);
  EXPECT_EQ(m.at("seed").get<std::uint64_t>(), 11u);
  EXPECT_TRUE(m.at("settings").at("randomization").at("enabled").get<bool>());
  const nlohmann::json& draws = m.at("randomization").at("draws");
  ASSERT_EQ(draws.size(), 2u);  // per frame
  EXPECT_NE(draws[0], draws[1]);
  const DomainRandomization r;
  for (const auto& d : draws) {
    EXPECT_GE(d.at("exposure_ev_delta").get<double>(), r.exposure_ev_delta_min);
    EXPECT_LE(d.at("exposure_ev_delta").get<double>(), r.exposure_ev_delta_max);
    EXPECT_GE(d.at("density").get<double>(), r.density_min);
    EXPECT_LE(d.at("density").get<double>(), r.density_max);
    EXPECT_GE(d.at("sun_intensity_scale").get<double>(), r.sun_intensity_scale_min);
    EXPECT_LE(d.at("sun_intensity_scale").get<double>(), r.sun_intensity_scale_max);
    EXPECT_GE(d.at("texture_contrast_scale").get<double>(), r.texture_contrast_scale_min);
    EXPECT_LE(d.at("texture_contrast_scale").get<double>(), r.texture_contrast_scale_max);
    EXPECT_GE(d.at("texture_detail_scale").get<double>(), r.texture_detail_scale_min);
    EXPECT_LE(d.at("texture_detail_scale").get<double>(), r.texture_detail_scale_max);
  }
  EXPECT_NE(draws[0].at("texture_contrast_scale"), draws[1].at("texture_contrast_scale"));
  // The mounting moved within its range (height and tilt of the rig on the vehicle).
  const double z = m.at("T_vehicle_lidar")[11].get<double>();
  EXPECT_NE(z, 1.73);
  EXPECT_LE(std::abs(z - 1.73), r.mount_height_delta_m + 1e-9);

  // Regenerating a frame from the manifest gives the same frame.
  const GeneratedFrame again = regenerate_frame(m, 1, 1);
  const GeneratedFrame orig =
      SequenceGenerator(settings_from_json(m.at("settings"), "m")).frame(1, 2);
  ASSERT_EQ(again.cloud.size(), orig.cloud.size());
  EXPECT_EQ(std::memcmp(again.cloud.points.data(), orig.cloud.points.data(),
                        orig.cloud.size() * sizeof(LidarPoint)),
            0);
  EXPECT_EQ(cv::norm(again.image, orig.image, cv::NORM_INF), 0.0);
  for (const auto& d : {a, b, c}) fs::remove_all(d);
}

TEST(DomainRandomization, TheDrawnExposureIsACompensationUnderAutoExposure) {
  // Without auto-exposure (fixture) the drawn stops move the fixed exposure; with it (kitti)
  // they are added after metering, which would otherwise undo a shift of its range's centre.
  for (const char* preset : {"fixture", "kitti"}) {
    GenerateSettings s = randomized(temp_dir("ae"), 5, true);
    const GenerateSettings p = generate_preset(preset);
    s.render = p.render;
    const SequenceGenerator gen(s);
    for (std::size_t k = 0; k < 2; ++k) {
      const double delta = gen.domain_draw(k).exposure_ev_delta;
      const RenderSettings r = gen.render_settings(k);
      EXPECT_EQ(r.auto_exposure, std::string(preset) == "kitti");
      if (r.auto_exposure) {
        EXPECT_EQ(r.exposure_ev, p.render.exposure_ev) << preset;
        EXPECT_EQ(r.exposure_compensation_ev, delta) << preset;
      } else {
        EXPECT_EQ(r.exposure_ev, p.render.exposure_ev + delta) << preset;
        EXPECT_EQ(r.exposure_compensation_ev, 0.0) << preset;
      }
    }
  }
}

TEST(DomainRandomization, PerSequenceDrawsOnceAndOffLeavesTheManifestAsItWas) {
  GenerateSettings s = randomized(temp_dir("seq"), 3, false);
  const SequenceGenerator gen(s);
  const nlohmann::json d0 = to_json(gen.domain_draw(0)), d1 = to_json(gen.domain_draw(1));
  EXPECT_EQ(d0, d1);
  GenerateSettings p = s;
  p.randomization.per_frame = true;
  const SequenceGenerator per_frame(p);
  EXPECT_NE(to_json(per_frame.domain_draw(0)), to_json(per_frame.domain_draw(1)));
  // Off: no randomization key, default draws, the fixture's rig untouched.
  GenerateSettings off = generate_preset("fixture");
  EXPECT_FALSE(settings_to_json(off).contains("randomization"));
  const SequenceGenerator plain(off);
  EXPECT_EQ(to_json(plain.domain_draw(0)), to_json(DomainDraw{}));
  EXPECT_NEAR(plain.T_vehicle_lidar().translation().z(), 1.73, 1e-12);
  // The settings round-trip through JSON, ranges included.
  s.randomization.density_max = 1.5;
  const GenerateSettings back = settings_from_json(settings_to_json(s), "test");
  EXPECT_EQ(back.randomization.density_max, 1.5);
  EXPECT_TRUE(back.randomization.enabled);
}

TEST(DomainRandomization, BadRangesAreRefusedNamingTheField) {
  GenerateSettings s = randomized(temp_dir("bad"), 1, false);
  s.randomization.noise_scale_min = 3.0;  // above the max
  try {
    s.validate();
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("noise_scale"), std::string::npos) << e.what();
  }
  s = randomized(temp_dir("bad"), 1, false);
  s.randomization.mount_tilt_deg = -1;
  EXPECT_THROW(s.validate(), ConfigError);
}

TEST(DomainRandomization, SettingsPatchAndTheKittiPreset) {
  const GenerateSettings d = generate_preset("default");
  const GenerateSettings p =
      apply_settings_patch(d, nlohmann::json::parse(R"({"render": {"exposure_ev": -1.25},
                                   "lidar_sim": {"intensity_gain": 2.0},
                                   "randomization": {"enabled": true, "density_max": 2.0}})"),
                           "patch");
  EXPECT_EQ(p.render.exposure_ev, -1.25);
  EXPECT_EQ(p.lidar_sim.intensity_gain, 2.0);
  EXPECT_TRUE(p.randomization.enabled);
  EXPECT_EQ(p.randomization.density_max, 2.0);
  EXPECT_EQ(p.render.gamma, d.render.gamma);  // untouched keys keep the preset's values
  EXPECT_THROW(apply_settings_patch(d, nlohmann::json::parse(R"({"render": {"gama": 2}})"), "x"),
               ConfigError);

  const GenerateSettings k = generate_preset("kitti");
  EXPECT_NO_THROW(k.validate());
  EXPECT_EQ(k.preset, "kitti");
  EXPECT_EQ(k.scene, "street-kitti");
  EXPECT_TRUE(fs::exists(scenes::resolve_scene_path(k.scene)));
  EXPECT_NE(k.lidar_sim.intensity_gain, 1.0);
  EXPECT_NE(k.render.gamma, d.render.gamma);
  EXPECT_THROW(generate_preset("kitty"), ConfigError);
}

TEST(DomainRandomization, TextureContrastAndDetailRoundTripAndAreDrawnAsStated) {
  // The kitti preset raises them; the default keeps the patterns as designed (1 and 0).
  const GenerateSettings d = generate_preset("default");
  EXPECT_EQ(d.render.texture_contrast, 1.0);
  EXPECT_EQ(d.render.texture_detail, 0.0);
  const GenerateSettings k = generate_preset("kitti");
  EXPECT_GT(k.render.texture_contrast, 1.0);
  EXPECT_GT(k.render.texture_detail, 0.0);
  // Through the manifest's settings JSON and the settings patch.
  const nlohmann::json j = settings_to_json(k);
  EXPECT_EQ(j.at("render").at("texture_contrast").get<double>(), k.render.texture_contrast);
  EXPECT_EQ(j.at("render").at("texture_detail").get<double>(), k.render.texture_detail);
  const GenerateSettings back = settings_from_json(j, "manifest");
  EXPECT_EQ(back.render.texture_contrast, k.render.texture_contrast);
  EXPECT_EQ(back.render.texture_detail, k.render.texture_detail);
  const GenerateSettings p = apply_settings_patch(
      d, nlohmann::json::parse(R"({"render": {"texture_contrast": 2.5, "texture_detail": 0.5}})"),
      "patch");
  EXPECT_EQ(p.render.texture_contrast, 2.5);
  EXPECT_EQ(p.render.texture_detail, 0.5);
  // Bad values: a clear ConfigError naming the field.
  for (const char* bad :
       {R"({"render": {"texture_contrast": -1}})", R"({"render": {"texture_contrast": 11}})",
        R"({"render": {"texture_contrast": "high"}})", R"({"render": {"texture_detail": 5}})",
        R"({"randomization": {"enabled": true, "texture_contrast_scale_min": 2,
                                                "texture_contrast_scale_max": 1}})",
        R"({"randomization": {"enabled": true,
                                                "texture_detail_scale_max": 9}})"})
    expect_patch_refused(d, bad, {"texture_contrast", "texture_detail"});
  // Randomised per frame: each frame's factors within the stated ranges, applied to the preset.
  GenerateSettings r = k;
  r.randomization.enabled = true;
  r.randomization.per_frame = true;
  const SequenceGenerator gen(r);
  for (std::size_t f = 0; f < 4; ++f) {
    const DomainDraw draw = gen.domain_draw(f);
    EXPECT_GE(draw.texture_contrast_scale, r.randomization.texture_contrast_scale_min);
    EXPECT_LE(draw.texture_contrast_scale, r.randomization.texture_contrast_scale_max);
    EXPECT_GE(draw.texture_detail_scale, r.randomization.texture_detail_scale_min);
    EXPECT_LE(draw.texture_detail_scale, r.randomization.texture_detail_scale_max);
  }
  EXPECT_NE(gen.domain_draw(0).texture_contrast_scale, gen.domain_draw(1).texture_contrast_scale);
  // A fixed range still draws, so fixing it leaves the other draws as they were.
  GenerateSettings fixed = r;
  fixed.randomization.texture_contrast_scale_min = fixed.randomization.texture_contrast_scale_max;
  const SequenceGenerator gen_fixed(fixed);
  EXPECT_EQ(gen_fixed.domain_draw(2).exposure_ev_delta, gen.domain_draw(2).exposure_ev_delta);
  EXPECT_EQ(gen_fixed.domain_draw(2).texture_contrast_scale,
            fixed.randomization.texture_contrast_scale_max);
}

TEST(DomainRandomization, RoadWearIsTheKittiPresetsOwnAndRoundTrips) {
  // The default keeps the road with the other patterns (1); kitti tones it down (issue #27).
  const GenerateSettings d = generate_preset("default");
  EXPECT_EQ(d.render.road_wear, 1.0);
  const GenerateSettings k = generate_preset("kitti");
  EXPECT_GT(k.render.road_wear, 0.0);
  EXPECT_LT(k.render.road_wear, 1.0);
  const nlohmann::json j = settings_to_json(k);
  EXPECT_EQ(j.at("render").at("road_wear").get<double>(), k.render.road_wear);
  EXPECT_EQ(settings_from_json(j, "manifest").render.road_wear, k.render.road_wear);
  // A manifest written before the key existed reads as the road as it was.
  nlohmann::json old = settings_to_json(d);
  old.at("render").erase("road_wear");
  EXPECT_EQ(settings_from_json(old, "manifest").render.road_wear, 1.0);
  for (const char* bad : {R"({"render": {"road_wear": -0.1}})", R"({"render": {"road_wear": 5}})",
                          R"({"render": {"road_wear": "smooth"}})"})
    expect_patch_refused(d, bad, {"road_wear"});
}

}  // namespace
}  // namespace calibench::render
