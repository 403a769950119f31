#pragma once
// A fast PNG encoder for the generated images and masks: each row filtered with one fixed
// PNG filter (no per-row search), the zlib stream made by libdeflate at level 1 or by Huffman
// coding alone. For a rendered 1242x375 frame that is 4.7 ms against OpenCV's 21 ms (libpng
// and zlib), and masks 2.8x smaller at the same speed (bench_render BM_Encode). The files are
// ordinary PNGs (8-bit grey or RGB, 16-bit grey), so every reader decodes them to the same
// pixels (tested against cv::imdecode).
#include <string>

#include <opencv2/core.hpp>

#include "calibench/render/deflate.hpp"

namespace calibench::render {

/// The PNG filter applied to every row (PNG filter types 1, 2 and 4). Up, the default, gave
/// the best speed for its size on rendered frames: image 0.85 MB against Paeth's 0.83 MB at
/// 1.4x the speed; masks 8 KB against Sub's 13 KB.
enum class PngFilter { kSub = 1, kUp = 2, kPaeth = 4 };

/// Encode a CV_8UC1, CV_8UC3 (BGR, as OpenCV stores colour; written as PNG's RGB) or CV_16UC1
/// image. Other types throw Error.
/// How the filtered rows are compressed: deflate (libdeflate, level 1), Huffman coding of the
/// bytes alone (zlib's Z_HUFFMAN_ONLY: rendered images with sensor noise leave string
/// matching few matches, so it gives a file as small at a fraction of the time), or string
/// matching only at the distances where image rows repeat: the previous byte, the previous
/// pixel, the row above (render::zlib_fixed_distances). For masks that is as small as
/// deflate and 9x faster (bench_render BM_Encode).
using PngCoder = ZlibCoder;

std::string encode_png(const cv::Mat& image, PngFilter filter = PngFilter::kUp,
                       PngCoder coder = PngCoder::kDeflate);

}  // namespace calibench::render
