// Tests of the renderer's textures and image formation: batched noise and prepared textures
// bit for bit, bounded deterministic noise, the sensor noise's sigma, and the AVX-512, AVX2 and
// scalar paths giving the same bytes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <random>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/simd.hpp"
#include "calibench/render/generate.hpp"
#include "calibench/render/image_formation.hpp"
#include "calibench/render/texture.hpp"
#include "render_fixtures.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::render;

TEST(Textures, BatchedNoiseAndPreparedTexturesGiveTheSameBits) {
  // The renderer asks each hit for its fbm query, evaluates the band's queries sixteen or eight
  // at a time (AVX-512 or AVX2 where the CPU has it) and then the pattern with the value, on
  // textures whose per-object constants are prepared once. Every albedo must equal
  // evaluate(texture, point), bit for bit, and every batched fbm value fbm's, on every path.
  std::mt19937 gen(31);
  std::uniform_real_distribution<float> coord(-3000.f, 3000.f), small(-2.f, 2.f), fp(0.f, 1.5f);
  std::vector<FbmQuery> queries(4001);
  for (std::size_t i = 0; i < queries.size(); ++i) {
    FbmQuery& q = queries[i];
    q.x = i % 2 ? coord(gen) : small(gen);
    q.y = i % 3 ? coord(gen) : small(gen);
    q.octaves = static_cast<int>(i % 13);  // 0 (none) to 12, past one vector of eight
    q.footprint = i % 4 == 0 ? 0.f : i % 4 == 1 ? 0.01f * fp(gen) : fp(gen);
    q.seed = static_cast<std::uint32_t>(gen());
  }
  const auto same = [](float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; };
  // Each kernel the host can run: AVX-512 (16 lanes), AVX2 (8 lanes), scalar.
  for (const char* path : {"fastest", "CALIBENCH_NO_AVX512", "CALIBENCH_NO_AVX2"}) {
    const bool narrower = std::strcmp(path, "fastest") != 0;
    if (narrower) setenv(path, "1", 1);
    std::vector<float> out(queries.size(), -1.f);
    fbm_batch(queries.data(), queries.size(), out.data());
    std::size_t differ = 0, untouched = 0, faded = 0;
    for (std::size_t i = 0; i < queries.size(); ++i) {
      const FbmQuery& q = queries[i];
      if (q.octaves == 0) {
        untouched += out[i] == -1.f;
        continue;
      }
      differ += !same(out[i], fbm(q.x, q.y, q.octaves, q.footprint, q.seed));
      faded += out[i] == 0.5f;
    }
    if (narrower) unsetenv(path);
    EXPECT_EQ(differ, 0u) << path;
    EXPECT_EQ(untouched, queries.size() / 13 + 1);  // queries without octaves are left alone
    EXPECT_GT(faded, 0u);                           // footprints above 1 m fade every octave out
  }
  for (Pattern p : {Pattern::kFacade, Pattern::kAsphalt, Pattern::kConcrete, Pattern::kFoliage,
                    Pattern::kBark, Pattern::kLaneMarking, Pattern::kChecker, Pattern::kPlain}) {
    for (const float contrast : {1.f, 3.f}) {
      Texture t;
      t.pattern = p;
      t.seed = 12345u;
      t.albedo = Eigen::Vector3f(0.4f, 0.3f, 0.2f);
      t.contrast = contrast;  // and texture detail with it: the kitti preset's textures
      t.detail = contrast == 1.f ? 0.f : 1.5f;
      Texture prepared = t;
      prepare(prepared);
      EXPECT_EQ(prepared.facade.has_value(), p == Pattern::kFacade);
      std::vector<SurfacePoint> points(500);
      std::vector<FbmQuery> q(points.size());
      for (std::size_t i = 0; i < points.size(); ++i) {
        SurfacePoint& sp = points[i];
        sp.position = Eigen::Vector3f(coord(gen) * 0.01f, coord(gen) * 0.01f, small(gen) * 5.f);
        sp.normal = i % 3 == 0 ? Eigen::Vector3f(0.f, 0.f, 1.f)
                               : Eigen::Vector3f(small(gen), small(gen), 0.1f).normalized();
        sp.footprint_m = i % 5 == 0 ? 0.f : 0.05f * fp(gen);
        q[i] = fbm_query(prepared, sp);
      }
      std::vector<float> noise(points.size(), 0.f);
      fbm_batch(q.data(), q.size(), noise.data());
      std::size_t differ = 0;
      for (std::size_t i = 0; i < points.size(); ++i) {
        const Eigen::Vector3f a = evaluate(t, points[i]);
    EXPECT_EQ(differ, 0u) << to_string(p);
        const Eigen::Vector3f b = evaluate(prepared, points[i], noise[i]);
        differ += !(same(a.x(), b.x()) && same(a.y(), b.y()) && same(a.z(), b.z()));
      }
      EXPECT_EQ(differ, 0u) << to_string(p) << " at contrast " << contrast;
    }
  }
}

TEST(Textures, NoiseIsBoundedAndDeterministic) {
  for (int i = 0; i < 1000; ++i) {
    const float x = 0.37f * i - 100.f, y = 0.11f * i;
    const float v = value_noise(x, y, 5u);
    EXPECT_GE(v, 0.f);
    EXPECT_LE(v, 1.f);
    EXPECT_EQ(v, value_noise(x, y, 5u));
    const float f = fbm(x, y, 5, 0.f, 9u);
    EXPECT_GE(f, 0.f);
    EXPECT_LE(f, 1.f);
  }
  // Every pattern returns albedo in [0, 1], also at the largest texture contrast and detail.
  for (Pattern p : {Pattern::kFacade, Pattern::kAsphalt, Pattern::kConcrete, Pattern::kFoliage,
                    Pattern::kBark, Pattern::kLaneMarking, Pattern::kChecker})
    for (const float contrast : {1.f, 10.f}) {
      Texture t;
      t.pattern = p;
      t.contrast = contrast;
      t.detail = contrast == 1.f ? 0.f : 4.f;
      for (int i = 0; i < 200; ++i) {
        SurfacePoint sp;
        sp.position = Eigen::Vector3f(0.13f * i, -0.07f * i, 0.05f * i);
        sp.normal = i % 2 ? Eigen::Vector3f::UnitZ() : Eigen::Vector3f(0.f, -1.f, 0.f);
        const Eigen::Vector3f c = evaluate(t, sp);
        EXPECT_TRUE((c.array() >= 0.f).all() && (c.array() <= 1.f).all())
            << to_string(p) << " at contrast " << contrast;
      }
    }
  EXPECT_EQ(parse_pattern("facade"), Pattern::kFacade);
  EXPECT_THROW(parse_pattern("marble"), ConfigError);
}

TEST(ImageFormation, SensorNoiseHasTheConfiguredSigma) {
  // Constant radiance through a linear camera (no tone curve, gamma 1, no vignetting): the
  // output's standard deviation is sqrt(shot^2 * e + read^2) in [0, 1] units.
  RenderSettings s = flat_settings(1);
  s.sensor_noise = true;
  s.shot_noise = 0.02;
  s.read_noise = 0.01;
  const float e = 0.3f;
  const cv::Mat radiance(200, 300, CV_32FC3, cv::Scalar(e, e, e));
  const CameraModel cam = parse_camera_spec("300,200,200,200,149.5,99.5");
  const cv::Mat out = develop(radiance, cam, s, 99, 2);
  cv::Scalar mean, sd;
  cv::meanStdDev(out.reshape(1), mean, sd);
  const double expected = std::sqrt(0.02 * 0.02 * e + 0.01 * 0.01) * 255.0;
  // 180k samples: the sample sigma is within 1% of the truth at many sigmas; 3% allows for
  // the 8-bit quantisation (adds 1/12 level^2 of variance).
  EXPECT_NEAR(sd[0], std::sqrt(expected * expected + 1.0 / 12.0), 0.03 * expected);
  EXPECT_NEAR(mean[0], e * 255.0, 0.05);
  // Same seed, same image; another seed, another image.
  EXPECT_EQ(cv::norm(out, develop(radiance, cam, s, 99, 1), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(out, develop(radiance, cam, s, 98, 1), cv::NORM_INF), 0.0);
}

TEST(ImageFormation, AutoExposureMetersTheTargetGreyLevel) {
  // A linear-clip camera with display gamma 1.4, no vignetting: constant radiance L develops to
  // 255 (2^ev L)^(1 / 1.4), so the target grey T needs ev = log2((T / 255)^1.4 / L).
  RenderSettings s = flat_settings(1);
  s.gamma = 1.4;
  s.auto_exposure = true;
  s.auto_exposure_target = 94.0;
  s.exposure_ev = -1.0;
  s.auto_exposure_range_ev = 3.0;
  const CameraModel cam = parse_camera_spec("300,200,200,200,149.5,99.5");
  const float L = 0.2f;
  const cv::Mat flat(200, 300, CV_32FC3, cv::Scalar(L, L, L));
  const double expected = std::log2(std::pow(94.0 / 255.0, 1.4) / L);
  // Within what 8 bits resolve: half a grey level is 0.011 stops here.
  EXPECT_NEAR(metered_exposure_ev(flat, cam, s), expected, 0.02);
  // A scene of dark and bright halves, vignetting and noise on: the developed image's mean grey
  // level is the target (the noise is zero-mean; clipping at 255 is part of the metering).
  s.vignetting = true;
  s.vignetting_strength = 0.3;
  s.sensor_noise = true;
  cv::Mat scene(200, 300, CV_32FC3, cv::Scalar(0.05, 0.04, 0.03));
  scene(cv::Rect(150, 0, 150, 200)).setTo(cv::Scalar(1.5, 1.6, 1.8));
  const cv::Mat out = develop(scene, cam, s, 7, 2);
  cv::Mat grey;
  cv::cvtColor(out, grey, cv::COLOR_BGR2GRAY);
  EXPECT_NEAR(cv::mean(grey)[0], 94.0, 1.5);
  // Compensation shifts the metered exposure: +1 stop brightens the dark half by 2^(1/1.4).
  s.sensor_noise = false;
  s.vignetting = false;
  s.exposure_compensation_ev = 1.0;
  const cv::Mat brighter = develop(flat, cam, s, 7, 1);
  EXPECT_NEAR(cv::mean(brighter)[0], 94.0 * std::pow(2.0, 1.0 / 1.4), 1.5);
  // Out of reach within the range: the range's end (the shutter and gain limits).
  s.exposure_compensation_ev = 0.0;
  s.auto_exposure_range_ev = 0.5;
  EXPECT_DOUBLE_EQ(metered_exposure_ev(cv::Mat(200, 300, CV_32FC3, cv::Scalar(0.001, 0.001, 0.001)),
                                       cam, s),
                   -0.5);
  EXPECT_DOUBLE_EQ(metered_exposure_ev(cv::Mat(200, 300, CV_32FC3, cv::Scalar(50, 50, 50)), cam, s),
                   -1.5);
  // Off: the fixed exposure, as before.
  s.auto_exposure = false;
  EXPECT_LE(cv::norm(develop(flat, cam, s, 7, 1),
                     cv::Mat(200, 300, CV_8UC3,
                             cv::Scalar::all(std::lround(255.0 * std::pow(L * 0.5, 1.0 / 1.4)))),
                     cv::NORM_INF),
            1.0);  // the tone table's quantisation
  // Bad values name the field.
  s.auto_exposure_target = 300;
  try {
    s.validate();
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("auto_exposure_target"), std::string::npos) << e.what();
  }
}

TEST(ImageFormation, Avx512Avx2AndScalarPathsGiveTheSameBytes) {
  // develop() runs whole rows sixteen pixels at a time where the CPU has AVX-512 (with VBMI),
  // and its noise and tone curve eight values at a time where it has AVX2;
  // CALIBENCH_NO_AVX512 selects the AVX2 path, CALIBENCH_NO_AVX2 the scalar loop. Radiance
  // from below 0 to past the filmic curve's end, an odd width (partial vectors in each row),
  // vignetting, both tone curves, with and without noise: every byte must agree.
  if (!calibench::use_avx2()) GTEST_SKIP() << "no AVX2 on this CPU: one path only";
  cv::Mat radiance(37, 203, CV_32FC3);
  cv::randu(radiance, -0.2, 12.0);
  radiance.at<cv::Vec3f>(3, 5) = cv::Vec3f(0.f, -0.f, 8.f);
  const CameraModel cam = parse_camera_spec("203,37,180,180,101.0,18.0");
  for (const bool noise : {true, false})
    for (const bool filmic : {true, false}) {
      RenderSettings s;
      s.sensor_noise = noise;
      s.filmic = filmic;
      s.vignetting = true;
      const cv::Mat fast = develop(radiance, cam, s, 7, 2);
      ASSERT_EQ(setenv("CALIBENCH_NO_AVX512", "1", 1), 0);
      const cv::Mat avx2 = develop(radiance, cam, s, 7, 2);
      ASSERT_EQ(unsetenv("CALIBENCH_NO_AVX512"), 0);

      ASSERT_EQ(setenv("CALIBENCH_NO_AVX2", "1", 1), 0);
      const cv::Mat scalar = develop(radiance, cam, s, 7, 2);
      ASSERT_EQ(unsetenv("CALIBENCH_NO_AVX2"), 0);
      EXPECT_EQ(cv::norm(fast, scalar, cv::NORM_INF), 0.0)
          << "noise " << noise << " filmic " << filmic;
      EXPECT_EQ(cv::norm(avx2, scalar, cv::NORM_INF), 0.0)
          << "noise " << noise << " filmic " << filmic;
    }
}
