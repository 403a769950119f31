#include "calibench/validate/robustness.hpp"

#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"

namespace calibench::validate {

Frame apply_load_time_param(const Frame& frame, RobustnessParam param, double value,
                            std::uint64_t seed) {
  if (!is_load_time(param))
    throw ConfigError(fmt::format(
        "robustness parameter '{}' needs the synthetic sequence regenerated; it cannot be "
        "applied to a loaded frame",
        to_string(param)));
  Frame out = frame;
  if (value == 0.0) return out;
  Rng rng(mix_seed(seed, 0x20B057, static_cast<std::uint64_t>(param)));
  switch (param) {
    case RobustnessParam::kIntrinsicsError:
      out.camera.fx *= 1.0 + value;
      out.camera.fy *= 1.0 + value;
      break;
    case RobustnessParam::kImageNoiseSigma: {
      if (out.image.empty()) break;
      cv::Mat img = frame.image.clone();
      CV_Assert(img.depth() == CV_8U);
      const int channels = img.channels();
      for (int r = 0; r < img.rows; ++r) {
        auto* row = img.ptr<unsigned char>(r);
        for (int c = 0; c < img.cols * channels; ++c) {
          const double v = row[c] + rng.normal(0.0, value);
          row[c] = static_cast<unsigned char>(std::clamp(std::lround(v), 0L, 255L));
        }
      }
      out.image = img;
      break;
    }
    case RobustnessParam::kImageBlurSigma: {
      if (out.image.empty()) break;
      const int half = static_cast<int>(std::ceil(3.0 * value));
      cv::GaussianBlur(frame.image, out.image, cv::Size(2 * half + 1, 2 * half + 1), value, value,
                       cv::BORDER_REFLECT);
      break;
    }
    case RobustnessParam::kRangeNoiseSigma:
      for (auto& p : out.cloud.points) {
        const double r = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
        const double n = rng.normal(0.0, value);
        if (r <= 1e-9) continue;
        const double s = std::max(0.0, r + n) / r;
        p.x = static_cast<float>(p.x * s);
        p.y = static_cast<float>(p.y * s);
        p.z = static_cast<float>(p.z * s);
      }
      break;
    case RobustnessParam::kRayDropRate: {
      std::vector<std::size_t> keep;
      keep.reserve(frame.cloud.size());
      for (std::size_t i = 0; i < frame.cloud.size(); ++i)
        if (rng.uniform() >= value) keep.push_back(i);
      out.cloud = frame.cloud.select(keep);
      break;
    }
    case RobustnessParam::kTimeOffset:
    case RobustnessParam::kSceneDensity:
      break;
  }
  return out;
}

}  // namespace calibench::validate
