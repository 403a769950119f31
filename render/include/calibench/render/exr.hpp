#pragma once
// The generator's EXR encoding: core's one OpenEXR writer (core/exr.hpp, the layout and every
// compression) plus a faster ZIP encoder. Its ZIP files are made through OpenEXRCore with
// libdeflate (or the run coder) as the deflate coder, 1.8x faster than OpenEXR 3.1's zlib
// path. Writes go through memory and write_file_atomic, so a killed run never leaves a
// half-written file. Reading is core's kitti::read_exr.
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

#include "calibench/core/exr.hpp"
#include "calibench/render/deflate.hpp"

namespace calibench::render {

using kitti::ExrCompression;
using kitti::parse_exr_compression;
using kitti::to_string;

/// Encode a CV_32F (channel "Y") or CV_32FC3 (Mat channels 0, 1, 2 = "B", "G", "R") image:
/// ZIP here, every other compression through kitti::encode_exr.
/// `zip_coder` makes ZIP's zlib streams: kDeflate (libdeflate) for smooth images such as depth,
/// whose repeats lie at many distances; kRuns for piecewise-constant ones such as the normals
/// of faceted meshes, whose repeats lie at the previous pixel and the row above: as small, 2x
/// faster (bench_render BM_Encode). Every reader decodes either.
std::string encode_exr_fast(const cv::Mat& image,
                            ExrCompression compression = ExrCompression::kZip,
                            ZlibCoder zip_coder = ZlibCoder::kDeflate);
/// encode_exr_fast + write_file_atomic.
void write_exr_atomic(const std::filesystem::path& path, const cv::Mat& image,
                      ExrCompression compression = ExrCompression::kZip,
                      ZlibCoder zip_coder = ZlibCoder::kDeflate);

}  // namespace calibench::render
