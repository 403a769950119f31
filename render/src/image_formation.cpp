#include "calibench/render/image_formation.hpp"

#include <algorithm>
#include <cmath>
#include <thread>
#include <vector>

#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"

namespace calibench::render {

Eigen::Vector3f Sky::radiance(const Eigen::Vector3f& d) const {
  const float up = d.z();
  Eigen::Vector3f c;
  if (up >= 0.f) {
    const float t = std::pow(up, 0.45f);
    c = horizon + (zenith - horizon) * t;
  } else {
    // Below the horizon: a hazy ground-coloured fade (only seen past the scene's edge).
    c = horizon * (0.55f + 0.45f * std::exp(8.f * up));
  }
  const float cs = d.dot(sun_direction);
  if (cs > 0.99996f) return c + sun_colour * 60.f;  // disc of ~0.5 degrees
  if (cs > 0.f) c += sun_colour * (0.35f * std::pow(cs, 64.f) + 0.08f * std::pow(cs, 6.f));
  return c;
}

namespace {

/// Two Gaussian numbers from a 64-bit hash (Box-Muller), deterministic per pixel.
inline void gauss2(std::uint64_t h, float& a, float& b) {
  const std::uint64_t h2 = splitmix64(h);
  const double u1 = (static_cast<double>(h >> 11) + 0.5) * 0x1.0p-53;
  const double u2 = static_cast<double>(h2 >> 11) * 0x1.0p-53;
  const double r = std::sqrt(-2.0 * std::log(u1));
  a = static_cast<float>(r * std::cos(2.0 * M_PI * u2));
  b = static_cast<float>(r * std::sin(2.0 * M_PI * u2));
}

}  // namespace

cv::Mat develop(const cv::Mat& radiance, const CameraModel& camera, const RenderSettings& s,
                std::uint64_t noise_seed, int threads) {
  if (radiance.type() != CV_32FC3) throw Error("develop: expected a CV_32FC3 radiance image");
  const int W = radiance.cols, H = radiance.rows;
  cv::Mat out(H, W, CV_8UC3);
  const float gain = static_cast<float>(std::exp2(s.exposure_ev));
  const float inv_gamma = static_cast<float>(1.0 / s.gamma);
  // Vignetting: brightness falls with the squared distance from the principal point, by
  // `vignetting_strength` at the farthest image corner (a smooth stand-in for cos^4).
  const double far_x = std::max(camera.cx + 0.5, W - 0.5 - camera.cx);
  const double far_y = std::max(camera.cy + 0.5, H - 0.5 - camera.cy);
  const float inv_r2 = static_cast<float>(1.0 / (far_x * far_x + far_y * far_y));
  const float vig = s.vignetting ? static_cast<float>(s.vignetting_strength) : 0.f;
  const float shot = static_cast<float>(s.shot_noise), read = static_cast<float>(s.read_noise);
  auto rows = [&](int y_begin, int y_end) {
    for (int y = y_begin; y < y_end; ++y) {
      const float* in = radiance.ptr<float>(y);
      unsigned char* o = out.ptr<unsigned char>(y);
      const float dy = static_cast<float>(y - camera.cy);
      for (int x = 0; x < W; ++x) {
        const float dx = static_cast<float>(x - camera.cx);
        const float v = gain * (1.f - vig * (dx * dx + dy * dy) * inv_r2);
        float n[3] = {0.f, 0.f, 0.f};
        if (s.sensor_noise) {
          const std::uint64_t h = splitmix64(
              noise_seed ^ (static_cast<std::uint64_t>(y) << 32 | static_cast<std::uint64_t>(x)));
          float extra;
          gauss2(h, n[0], n[1]);
          gauss2(splitmix64(h + 0x632BE59BD9B4E019ULL), n[2], extra);
        }
        for (int c = 0; c < 3; ++c) {
          float e = in[3 * x + c] * v;
          if (s.sensor_noise) e += n[c] * std::sqrt(shot * shot * std::max(e, 0.f) + read * read);
          e = std::max(e, 0.f);
          float d = s.filmic ? filmic_curve(e) : std::min(e, 1.f);
          d = std::pow(d, inv_gamma);
          // BGR output order.
          o[3 * x + (2 - c)] = static_cast<unsigned char>(std::min(255.f, d * 255.f + 0.5f));
        }
      }
    }
  };
  const int n = std::max(1, std::min(threads, H));
  std::vector<std::thread> pool;
  for (int t = 1; t < n; ++t) pool.emplace_back(rows, H * t / n, H * (t + 1) / n);
  rows(0, H / n);
  for (auto& th : pool) th.join();
  return out;
}

}  // namespace calibench::render
