#include "calibench/render/exr.hpp"

#include "calibench/core/exr.hpp"

#include <algorithm>
#include <cstring>
#include <memory>
#include <vector>

#include <fmt/format.h>
#include <openexr.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/simd.hpp"
#include "deflate.hpp"

namespace calibench::render {

namespace {

// ---------------------------------------------------------------------------------------------
// ZIP through OpenEXRCore, with libdeflate as the deflate coder.
//
// OpenEXR 3.1's C++ writer deflates with zlib, and zlib was 33% of a whole generated frame's
// CPU time (bench_render BM_WholeFrame; 58% of BM_Encode). libdeflate at level 1 makes the same
// kind of stream 1.2-2.6x faster and no larger. The file layout stays OpenEXR's own:
// OpenEXRCore writes the header, the chunk offset table and the chunks; only the chunk
// payloads are made here, following the ZIP_COMPRESSION definition of the OpenEXR file
// layout: per block of 16 scanlines, each line's channels in name order (B, G, R or Y) as
// little-endian float32; the bytes split into even and odd halves; each byte replaced by
// its difference from the previous one plus 128; then one zlib stream. A block whose stream
// would not be smaller is stored raw, which every reader recognises by its size.

constexpr int kZipLines = 16;

struct MemorySink {
  std::string data;
};

int64_t sink_write(exr_const_context_t, void* user, const void* buffer, uint64_t size,
                   uint64_t offset, exr_stream_error_func_ptr_t) {
  auto* sink = static_cast<MemorySink*>(user);
  const std::size_t end = static_cast<std::size_t>(offset + size);
  if (end > sink->data.size()) sink->data.resize(end);
  std::memcpy(&sink->data[static_cast<std::size_t>(offset)], buffer,
              static_cast<std::size_t>(size));
  return static_cast<int64_t>(size);
}

/// OpenEXRCore's last error message on this thread (its handler would print to stderr).
thread_local std::string core_error;

void exr_check(exr_result_t rv, const char* what) {
  if (rv != EXR_ERR_SUCCESS)
    throw Error(fmt::format("encode_exr: OpenEXR {} failed: {} ({})", what,
                            exr_get_default_error_message(rv), core_error));
}

using detail::thread_compressor;

/// ZIP's byte reordering and predictor: the even bytes of `raw`, then the odd ones, then each
/// byte replaced by its difference to the one before, + 128 (mod 256), the first kept. Loops
/// of one kind each into separate buffers, so that the compiler vectorises them (in place, the
/// predictor's dependence on the previous byte kept it scalar: 10 instructions per byte).
CALIBENCH_CLONES
void split_and_predict(const unsigned char* __restrict raw, std::size_t n,
                       unsigned char* __restrict split, unsigned char* __restrict out) {
  const std::size_t half = (n + 1) / 2;
  for (std::size_t i = 0; i < n / 2; ++i) {
    split[i] = raw[2 * i];
    split[half + i] = raw[2 * i + 1];
  }
  if (n % 2) split[half - 1] = raw[n - 1];
  if (n > 0) out[0] = split[0];
  for (std::size_t i = 1; i < n; ++i)
    out[i] = static_cast<unsigned char>(split[i] - split[i - 1] + 128);
}

/// The ZIP block payload of lines [y0, y0 + lines): raw bytes in `raw`, the zlib stream (or
/// the raw bytes, when that is not larger) in `out`.
void zip_block(const cv::Mat& img, int y0, int lines, ZlibCoder coder,
               std::vector<unsigned char>& raw, std::vector<unsigned char>& split,
               std::vector<unsigned char>& predicted, std::string& out) {
  const int W = img.cols, C = img.channels();
  const std::size_t n = sizeof(float) * static_cast<std::size_t>(W) * C * lines;
  raw.resize(n);
  // Scanline layout: channel c of every pixel of line y, for c in name order (Mat channel
  // order B, G, R is already alphabetical; "Y" is alone).
  float* dst = reinterpret_cast<float*>(raw.data());
  for (int y = y0; y < y0 + lines; ++y) {
    const float* row = img.ptr<float>(y);
    if (C == 1) {
      std::memcpy(dst, row, sizeof(float) * static_cast<std::size_t>(W));
    } else {
      float* b = dst;
      float* g = dst + W;
      float* r = dst + 2 * W;
      for (int x = 0; x < W; ++x) {
        b[x] = row[3 * x];
        g[x] = row[3 * x + 1];
        r[x] = row[3 * x + 2];
      }
    }
    dst += static_cast<std::size_t>(W) * C;
  }
  split.resize(n);
  predicted.resize(n);
  split_and_predict(raw.data(), n, split.data(), predicted.data());
  out.clear();
  if (coder == ZlibCoder::kHuffman) {
    zlib_huffman_only(predicted.data(), n, out);
  } else if (coder == ZlibCoder::kRuns) {
    // In each half, a pixel is 2 bytes, and the same channel one line up 2 * W * C bytes back.
    std::vector<std::uint32_t> distances = {1, 2};
    const std::size_t line = 2 * static_cast<std::size_t>(W) * C;
    if (line <= 32768) distances.push_back(static_cast<std::uint32_t>(line));
    zlib_fixed_distances(predicted.data(), n, distances, out);
  } else {
    out.resize(libdeflate_zlib_compress_bound(thread_compressor(), n));
    const std::size_t z =
        libdeflate_zlib_compress(thread_compressor(), predicted.data(), n,
                                 reinterpret_cast<unsigned char*>(&out[0]), out.size());
    out.resize(z == 0 ? n : z);  // 0: did not fit; stored raw below
  }
  if (out.size() >= n) out.assign(raw.begin(), raw.end());
}

std::string encode_exr_zip(const cv::Mat& img, ZlibCoder coder) {
  // The file is assembled in this thread's buffer and copied out at its final size: a fresh
  // buffer reserved for the worst case would be zeroed by the kernel page by page each time
  // (2 MB huge pages here), which cost more than the copy.
  thread_local MemorySink sink;
  sink.data.clear();
  exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
  init.user_data = &sink;
  init.write_fn = &sink_write;
  init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char* message) {
    core_error = message != nullptr ? message : "";
  };
  exr_context_t ctxt = nullptr;
  exr_check(exr_start_write(&ctxt, "memory", EXR_WRITE_FILE_DIRECTLY, &init), "start_write");
  struct Finish {
    exr_context_t* c;
    ~Finish() {
      if (*c) exr_finish(c);
    }
  } finish{&ctxt};
  int part = 0;
  exr_check(exr_add_part(ctxt, "", EXR_STORAGE_SCANLINE, &part), "add_part");
  exr_check(
      exr_initialize_required_attr_simple(ctxt, part, img.cols, img.rows, EXR_COMPRESSION_ZIP),
      "initialize_required_attr");
  const char* names3[] = {"B", "G", "R"};
  for (int c = 0; c < img.channels(); ++c)
    exr_check(exr_add_channel(ctxt, part, img.channels() == 1 ? "Y" : names3[c], EXR_PIXEL_FLOAT,
                              EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1),
              "add_channel");
  exr_check(exr_write_header(ctxt), "write_header");
  std::vector<unsigned char> raw, split, predicted;
  std::string out;
  for (int y0 = 0; y0 < img.rows; y0 += kZipLines) {
    zip_block(img, y0, std::min(kZipLines, img.rows - y0), coder, raw, split, predicted, out);
    exr_check(exr_write_scanline_chunk(ctxt, part, y0, out.data(), out.size()), "write_chunk");
  }
  exr_context_t done = ctxt;
  ctxt = nullptr;
  exr_check(exr_finish(&done), "finish");
  return sink.data;
}

}  // namespace

std::string encode_exr_fast(const cv::Mat& image, ExrCompression compression,
                            ZlibCoder zip_coder) {
  if (image.empty() || (image.type() != CV_32FC1 && image.type() != CV_32FC3))
    throw Error("encode_exr_fast: expected a non-empty CV_32F or CV_32FC3 image");
  const cv::Mat img = image.isContinuous() ? image : image.clone();
  // Every other compression is core's encoder, the one OpenEXR writer (core/exr.hpp).
  if (compression != ExrCompression::kZip) return kitti::encode_exr(img, compression);
  return encode_exr_zip(img, zip_coder);
}

void write_exr_atomic(const std::filesystem::path& path, const cv::Mat& image,
                      ExrCompression compression, ZlibCoder zip_coder) {
  write_file_atomic(path, encode_exr_fast(image, compression, zip_coder));
}

}  // namespace calibench::render
