#pragma once
// OpenEXR float32 images for the ground truth: depth (one channel "Y") and normals (three
// channels). The layout is core's (kitti::read_exr / write_exr): Mat channels 0, 1, 2 are the
// EXR channels "B", "G", "R", OpenCV's order, so a CV_32FC3 normal image (x, y, z) stores x
// in "B" and reads back identically through core, this module and cv::imread. This encoder
// adds a choice of compression (core's writer is ZIP only); its ZIP files are made through
// OpenEXRCore with libdeflate as the deflate coder, 1.8x faster than OpenEXR 3.1's zlib path.
// Writes go through memory and write_file_atomic, so a killed run never leaves a half-written file.
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

#include "calibench/render/deflate.hpp"

namespace calibench::render {

enum class ExrCompression { kNone, kZip, kPiz, kRle };
std::string to_string(ExrCompression c);
/// "none", "zip", "piz", "rle". Throws ConfigError otherwise.
ExrCompression parse_exr_compression(const std::string& name);

/// Encode a CV_32F (channel "Y") or CV_32FC3 (Mat channels 0, 1, 2 = "B", "G", "R") image.
/// `zip_coder` makes ZIP's zlib streams: kDeflate (libdeflate) for smooth images such as depth,
/// whose repeats lie at many distances; kRuns for piecewise-constant ones such as the normals
/// of faceted meshes, whose repeats lie at the previous pixel and the row above: as small, 2x
/// faster (bench_render BM_Encode). Every reader decodes either.
std::string encode_exr(const cv::Mat& image, ExrCompression compression = ExrCompression::kZip,
                       ZlibCoder zip_coder = ZlibCoder::kDeflate);
/// encode_exr + write_file_atomic.
void write_exr_atomic(const std::filesystem::path& path, const cv::Mat& image,
                      ExrCompression compression = ExrCompression::kZip,
                      ZlibCoder zip_coder = ZlibCoder::kDeflate);
/// Read a float EXR with a "Y" or "B", "G", "R" layout: CV_32F, or CV_32FC3 with Mat
/// channels 0, 1, 2 = "B", "G", "R". Throws DataError naming the file.
cv::Mat read_exr(const std::filesystem::path& path);

}  // namespace calibench::render
