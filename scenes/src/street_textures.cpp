// The procedural street's textures (street_parts.hpp).
#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "street_parts.hpp"

namespace calibench::scenes::street_parts {

cv::Vec3b to_bgr(const Vec3f& rgb) {
  auto c = [](float v) { return static_cast<unsigned char>(std::clamp(v, 0.0f, 1.0f) * 255.0f); };
  return {c(rgb.z()), c(rgb.y()), c(rgb.x())};
}

cv::Mat noise_texture(Rng& rng, const Vec3f& base, float amplitude) {
  cv::Mat image(128, 128, CV_8UC3);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const auto n = static_cast<float>(rng.uniform(-amplitude, amplitude));
      image.at<cv::Vec3b>(y, x) = to_bgr(base + Vec3f::Constant(n));
    }
  cv::GaussianBlur(image, image, cv::Size(3, 3), 0.0);
  return image;
}

// Square tiles with dark joints; `tiles` per texture repeat.
cv::Mat tile_texture(Rng& rng, const Vec3f& base, int tiles) {
  cv::Mat image = noise_texture(rng, base, 0.05f);
  const int step = image.cols / tiles;
  const cv::Scalar joint(to_bgr(0.6f * base)[0], to_bgr(0.6f * base)[1], to_bgr(0.6f * base)[2]);
  for (int k = 0; k <= tiles; ++k) {
    cv::line(image, {k * step, 0}, {k * step, image.rows}, joint, 2);
    cv::line(image, {0, k * step}, {image.cols, k * step}, joint, 2);
  }
  return image;
}

// Running-bond bricks: 8 courses per metre.
cv::Mat brick_texture(Rng& rng, const Vec3f& base) {
  cv::Mat image(128, 128, CV_8UC3, to_bgr(Vec3f(0.7f, 0.68f, 0.62f)));
  const int course = 16, brick = 32;
  for (int row = 0; row < 8; ++row) {
    const int offset = (row % 2) * brick / 2;
    for (int col = -1; col < 5; ++col) {
      const auto shade = static_cast<float>(rng.uniform(0.85, 1.1));
      const cv::Vec3b c = to_bgr(shade * base);
      cv::rectangle(image, cv::Point(col * brick + offset + 1, row * course + 1),
                    cv::Point(col * brick + offset + brick - 2, row * course + course - 2),
                    cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
    }
  }
  return image;
}

}  // namespace calibench::scenes::street_parts
