#pragma once
// The one OpenEXR writer: float32 images for the ground truth, depth (one channel "Y") and
// normals (three channels). Mat channels 0, 1, 2 are the EXR channels "B", "G", "R" (OpenCV's
// order), so what is written here reads back identically through kitti::read_exr and
// cv::imread. kitti::write_exr is encode_exr(kZip) plus an atomic write; render adds only a
// faster ZIP encoder for the generator's throughput (render/exr.hpp) and uses this one for
// every other compression.
#include <string>

#include <opencv2/core.hpp>

namespace calibench::kitti {

enum class ExrCompression { kNone, kZip, kPiz, kRle };
/// "none", "zip", "piz", "rle".
std::string to_string(ExrCompression c);
/// The inverse of to_string. Throws ConfigError naming the accepted names otherwise.
ExrCompression parse_exr_compression(const std::string& name);

/// The bytes of a float OpenEXR file (scan lines, OpenEXR's own encoder) of a non-empty CV_32F
/// or CV_32FC3 image. Throws Error for any other image.
std::string encode_exr(const cv::Mat& image, ExrCompression compression = ExrCompression::kZip);

}  // namespace calibench::kitti
