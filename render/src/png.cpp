#include "calibench/render/png.hpp"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "deflate.hpp"

namespace calibench::render {

namespace {

void put32(std::string& out, std::uint32_t v) {
  const char b[4] = {static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                     static_cast<char>(v >> 8), static_cast<char>(v)};
  out.append(b, 4);
}

/// Appends a chunk: length, type, data, and the CRC-32 of type and data.
void put_chunk(std::string& out, const char* type, const unsigned char* data, std::size_t n) {
  put32(out, static_cast<std::uint32_t>(n));
  const std::size_t start = out.size();
  out.append(type, 4);
  if (n > 0) out.append(reinterpret_cast<const char*>(data), n);
  const std::uint32_t crc = libdeflate_crc32(
      0, reinterpret_cast<const unsigned char*>(out.data()) + start, out.size() - start);
  put32(out, crc);
}

/// The bytes of row y as PNG stores them: RGB for BGR, big-endian 16-bit samples.
void raw_row(const cv::Mat& img, int y, unsigned char* dst) {
  const int W = img.cols;
  if (img.type() == CV_8UC1) {
    std::memcpy(dst, img.ptr<unsigned char>(y), static_cast<std::size_t>(W));
  } else if (img.type() == CV_8UC3) {
    const unsigned char* src = img.ptr<unsigned char>(y);
    for (int x = 0; x < W; ++x) {
      dst[3 * x + 0] = src[3 * x + 2];
      dst[3 * x + 1] = src[3 * x + 1];
      dst[3 * x + 2] = src[3 * x + 0];
    }
  } else {  // CV_16UC1
    const std::uint16_t* src = img.ptr<std::uint16_t>(y);
    for (int x = 0; x < W; ++x) {
      dst[2 * x + 0] = static_cast<unsigned char>(src[x] >> 8);
      dst[2 * x + 1] = static_cast<unsigned char>(src[x]);
    }
  }
}

/// PNG's Paeth predictor of byte c from its left (a), upper (b) and upper-left (d) neighbours.
inline unsigned char paeth(int a, int b, int d) {
  const int p = a + b - d;
  const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - d);
  return static_cast<unsigned char>(pa <= pb && pa <= pc ? a : pb <= pc ? b : d);
}

/// Filters row `cur` against `prev` (zeros above the first row) into out[0 .. n) (the filter
/// type byte goes before it). bpp: bytes per pixel, the distance to the left neighbour.
void filter_row(PngFilter f, const unsigned char* cur, const unsigned char* prev, std::size_t n,
                std::size_t bpp, unsigned char* out) {
  switch (f) {
    case PngFilter::kSub:
      for (std::size_t i = 0; i < bpp; ++i) out[i] = cur[i];
      for (std::size_t i = bpp; i < n; ++i)
        out[i] = static_cast<unsigned char>(cur[i] - cur[i - bpp]);
      break;
    case PngFilter::kUp:
      for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<unsigned char>(cur[i] - prev[i]);
      break;
    case PngFilter::kPaeth:
      for (std::size_t i = 0; i < bpp; ++i) out[i] = static_cast<unsigned char>(cur[i] - prev[i]);
      for (std::size_t i = bpp; i < n; ++i)
        out[i] = static_cast<unsigned char>(cur[i] - paeth(cur[i - bpp], prev[i], prev[i - bpp]));
      break;
  }
}

}  // namespace

std::string encode_png(const cv::Mat& image, PngFilter filter, PngCoder coder) {
  const int type = image.type();
  if (type != CV_8UC1 && type != CV_8UC3 && type != CV_16UC1)
    throw Error(
        fmt::format("encode_png: unsupported image type {} (expected CV_8UC1, CV_8UC3 or "
                    "CV_16UC1)",
                    type));
  if (image.empty()) throw Error("encode_png: empty image");
  const int W = image.cols, H = image.rows;
  const std::size_t bpp = type == CV_8UC1 ? 1 : type == CV_8UC3 ? 3 : 2;
  const std::size_t row_bytes = bpp * static_cast<std::size_t>(W);
  // The filtered image: per row a filter type byte and the filtered bytes.
  thread_local std::vector<unsigned char> filtered, rows, packed;
  filtered.resize((row_bytes + 1) * static_cast<std::size_t>(H));
  rows.assign(2 * row_bytes, 0);
  unsigned char* prev = rows.data();
  unsigned char* cur = rows.data() + row_bytes;
  for (int y = 0; y < H; ++y) {
    raw_row(image, y, cur);
    unsigned char* out = filtered.data() + (row_bytes + 1) * static_cast<std::size_t>(y);
    out[0] = static_cast<unsigned char>(filter);
    filter_row(filter, cur, prev, row_bytes, bpp, out + 1);
    std::swap(prev, cur);
  }
  // The zlib stream: `idat`, n bytes.
  const unsigned char* idat = packed.data();
  std::size_t n = 0;
  thread_local std::string stream;
  if (coder == PngCoder::kHuffman || coder == PngCoder::kRuns) {
    stream.clear();
    if (coder == PngCoder::kHuffman) {
      zlib_huffman_only(filtered.data(), filtered.size(), stream);
    } else {
      // A filtered row is its filter byte and row_bytes bytes: the row above is that far back.
      std::vector<std::uint32_t> distances = {1};
      if (bpp > 1) distances.push_back(static_cast<std::uint32_t>(bpp));
      if (row_bytes + 1 <= 32768) distances.push_back(static_cast<std::uint32_t>(row_bytes + 1));
      zlib_fixed_distances(filtered.data(), filtered.size(), distances, stream);
    }
    idat = reinterpret_cast<const unsigned char*>(stream.data());
    n = stream.size();
  } else {
    libdeflate_compressor* z = detail::thread_compressor();
    packed.resize(libdeflate_zlib_compress_bound(z, filtered.size()));
    n = libdeflate_zlib_compress(z, filtered.data(), filtered.size(), packed.data(), packed.size());
    if (n == 0) throw Error("encode_png: libdeflate_zlib_compress failed");
    idat = packed.data();
  }

  std::string out;
  out.reserve(n + 64);
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  out.append(reinterpret_cast<const char*>(kSignature), 8);
  unsigned char ihdr[13];
  for (int i = 0; i < 4; ++i) {
    ihdr[i] = static_cast<unsigned char>(static_cast<std::uint32_t>(W) >> (24 - 8 * i));
    ihdr[4 + i] = static_cast<unsigned char>(static_cast<std::uint32_t>(H) >> (24 - 8 * i));
  }
  ihdr[8] = type == CV_16UC1 ? 16 : 8;  // bit depth
  ihdr[9] = type == CV_8UC3 ? 2 : 0;    // colour type: truecolour or greyscale
  ihdr[10] = ihdr[11] = ihdr[12] = 0;   // deflate, adaptive filtering, no interlace
  put_chunk(out, "IHDR", ihdr, sizeof ihdr);
  put_chunk(out, "IDAT", idat, n);
  put_chunk(out, "IEND", nullptr, 0);
  return out;
}

}  // namespace calibench::render
