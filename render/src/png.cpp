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

/// LSB-first bit output, as deflate packs its bits.
class BitWriter {
 public:
  explicit BitWriter(std::string& out) : out_(out) {}
  void put(std::uint32_t bits, int n) {  // n <= 32
    acc_ |= static_cast<std::uint64_t>(bits) << count_;
    count_ += n;
    if (count_ >= 32) {
      const char b[4] = {static_cast<char>(acc_), static_cast<char>(acc_ >> 8),
                         static_cast<char>(acc_ >> 16), static_cast<char>(acc_ >> 24)};
      out_.append(b, 4);
      acc_ >>= 32;
      count_ -= 32;
    }
  }
  void flush() {  // to a byte boundary
    while (count_ > 0) {
      out_.push_back(static_cast<char>(acc_));
      acc_ >>= 8;
      count_ = count_ > 8 ? count_ - 8 : 0;
    }
  }

 private:
  std::string& out_;
  std::uint64_t acc_ = 0;
  int count_ = 0;
};

/// Huffman code lengths for symbol frequencies `freq` (0: unused), none above max_len: a
/// Huffman tree, then lengths over the limit clamped, the Kraft sum brought back under its
/// limit by lengthening the longest codes below the limit (the rarest symbols), and the code
/// made complete again by shortening codes while that still fits (the most frequent first).
/// zlib's inflate rejects an incomplete literal/length or code-length code, so the result is
/// always complete (Kraft sum exactly 1), except for a single symbol (one 1-bit code).
std::vector<int> code_lengths(const std::vector<std::uint64_t>& freq, int max_len) {
  const int n = static_cast<int>(freq.size());
  std::vector<int> len(freq.size(), 0);
  struct Node {
    std::uint64_t w;
    int left, right;
  };
  std::vector<Node> nodes;
  std::vector<int> heap;  // indices into nodes, min-heap on weight
  auto heavier = [&](int a, int b) { return nodes[a].w > nodes[b].w; };
  for (int i = 0; i < n; ++i)
    if (freq[static_cast<std::size_t>(i)] > 0) {
      nodes.push_back({freq[static_cast<std::size_t>(i)], -1 - i, 0});
      heap.push_back(static_cast<int>(nodes.size()) - 1);
    }
  if (heap.empty()) return len;
  if (heap.size() == 1) {  // one symbol still needs a one-bit code
    len[static_cast<std::size_t>(-1 - nodes[0].left)] = 1;
    return len;
  }
  std::make_heap(heap.begin(), heap.end(), heavier);
  while (heap.size() > 1) {
    std::pop_heap(heap.begin(), heap.end(), heavier);
    const int a = heap.back();
    heap.pop_back();
    std::pop_heap(heap.begin(), heap.end(), heavier);
    const int b = heap.back();
    heap.pop_back();
    nodes.push_back(
        {nodes[static_cast<std::size_t>(a)].w + nodes[static_cast<std::size_t>(b)].w, a, b});
    heap.push_back(static_cast<int>(nodes.size()) - 1);
    std::push_heap(heap.begin(), heap.end(), heavier);
  }
  // Depths by walking the tree from the root (leaves have left = -1 - symbol).
  std::vector<std::pair<int, int>> stack = {{heap[0], 0}};
  while (!stack.empty()) {
    const auto [node, depth] = stack.back();
    stack.pop_back();
    const Node& nd = nodes[static_cast<std::size_t>(node)];
    if (nd.left < 0) {
      len[static_cast<std::size_t>(-1 - nd.left)] = std::min(depth, max_len);
    } else {
      stack.push_back({nd.left, depth + 1});
      stack.push_back({nd.right, depth + 1});
    }
  }
  // Kraft: sum of 2^(max_len - len) must not exceed 2^max_len.
  std::uint64_t kraft = 0;
  for (int l : len)
    if (l > 0) kraft += std::uint64_t{1} << (max_len - l);
  const std::uint64_t limit = std::uint64_t{1} << max_len;
  while (kraft > limit) {
    int best = -1;  // a symbol with the longest code below the limit, the rarest among them
    for (int i = 0; i < n; ++i) {
      const int l = len[static_cast<std::size_t>(i)];
      if (l == 0 || l >= max_len) continue;
      if (best < 0 || l > len[static_cast<std::size_t>(best)] ||
          (l == len[static_cast<std::size_t>(best)] &&
           freq[static_cast<std::size_t>(i)] < freq[static_cast<std::size_t>(best)]))
        best = i;
    }
    const int l = len[static_cast<std::size_t>(best)]++;
    kraft -= std::uint64_t{1} << (max_len - l - 1);
  }
  while (kraft < limit) {
    // Shortening a code of length l adds 2^(max_len - l); some code always fits the deficit
    // (the longest ones add the least, and the deficit is a multiple of what they add).
    int best = -1;
    for (int i = 0; i < n; ++i) {
      const int l = len[static_cast<std::size_t>(i)];
      if (l <= 1 || (std::uint64_t{1} << (max_len - l)) > limit - kraft) continue;
      if (best < 0 || freq[static_cast<std::size_t>(i)] > freq[static_cast<std::size_t>(best)])
        best = i;
    }
    if (best < 0) throw Error("encode_png: cannot complete the Huffman code (internal error)");
    const int l = len[static_cast<std::size_t>(best)]--;
    kraft += std::uint64_t{1} << (max_len - l);
  }
  return len;
}

/// Canonical deflate codes for `len` (RFC 1951, 3.2.2), bit-reversed for LSB-first output.
std::vector<std::uint32_t> canonical_codes(const std::vector<int>& len) {
  int max_len = 0;
  for (int l : len) max_len = std::max(max_len, l);
  std::vector<std::uint32_t> count(static_cast<std::size_t>(max_len) + 1, 0),
      next(static_cast<std::size_t>(max_len) + 2, 0);
  for (int l : len)
    if (l > 0) ++count[static_cast<std::size_t>(l)];
  std::uint32_t code = 0;
  for (int bits = 1; bits <= max_len; ++bits) {
    code = (code + count[static_cast<std::size_t>(bits) - 1]) << 1;
    next[static_cast<std::size_t>(bits)] = code;
  }
  std::vector<std::uint32_t> codes(len.size(), 0);
  for (std::size_t i = 0; i < len.size(); ++i) {
    const int l = len[i];
    if (l == 0) continue;
    std::uint32_t c = next[static_cast<std::size_t>(l)]++, r = 0;
    for (int b = 0; b < l; ++b) r |= ((c >> b) & 1u) << (l - 1 - b);
    codes[i] = r;
  }
  return codes;
}

/// A zlib stream of `data` as one deflate block of literals with a dynamic Huffman code
/// (no string matching, zlib's Z_HUFFMAN_ONLY). For noisy images that is within a few per cent
/// of LZ77's size (sensor noise leaves few matches), at a fraction of its time.
void zlib_huffman_only(const unsigned char* data, std::size_t n, std::string& out) {
  std::vector<std::uint64_t> freq(257, 0);
  {
    std::uint64_t h[4][256] = {};  // four histograms, so that repeated bytes do not stall
    std::size_t i = 0;
    for (; i + 4 <= n; i += 4) {
      ++h[0][data[i]];
      ++h[1][data[i + 1]];
      ++h[2][data[i + 2]];
      ++h[3][data[i + 3]];
    }
    for (; i < n; ++i) ++h[0][data[i]];
    for (int s = 0; s < 256; ++s)
      freq[static_cast<std::size_t>(s)] = h[0][s] + h[1][s] + h[2][s] + h[3][s];
  }
  freq[256] = 1;  // end of block
  const std::vector<int> lit_len = code_lengths(freq, 15);
  const std::vector<std::uint32_t> lit_code = canonical_codes(lit_len);
  // The code lengths of the 257 literal/length codes and of one distance code (length 1,
  // never used), coded by the code-length alphabet without its run-length symbols.
  std::vector<int> all_lengths(lit_len.begin(), lit_len.end());
  all_lengths.push_back(1);
  std::vector<std::uint64_t> cl_freq(19, 0);
  for (int l : all_lengths) ++cl_freq[static_cast<std::size_t>(l)];
  const std::vector<int> cl_len = code_lengths(cl_freq, 7);
  const std::vector<std::uint32_t> cl_code = canonical_codes(cl_len);
  static const int kOrder[19] = {16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15};
  int hclen = 19;
  while (hclen > 4 && cl_len[static_cast<std::size_t>(kOrder[hclen - 1])] == 0) --hclen;

  out.push_back(static_cast<char>(0x78));  // deflate, 32 KiB window
  out.push_back(static_cast<char>(0x01));  // fastest; (0x7801 % 31) == 0
  BitWriter bw(out);
  bw.put(1, 1);          // BFINAL
  bw.put(2, 2);          // dynamic Huffman codes
  bw.put(257 - 257, 5);  // HLIT
  bw.put(1 - 1, 5);      // HDIST
  bw.put(static_cast<std::uint32_t>(hclen - 4), 4);
  for (int i = 0; i < hclen; ++i)
    bw.put(static_cast<std::uint32_t>(cl_len[static_cast<std::size_t>(kOrder[i])]), 3);
  for (int l : all_lengths)
    bw.put(cl_code[static_cast<std::size_t>(l)], cl_len[static_cast<std::size_t>(l)]);
  // The literals, then the end of the block.
  std::uint32_t table[256];
  int bits[256];
  for (int s = 0; s < 256; ++s) {
    table[s] = lit_code[static_cast<std::size_t>(s)];
    bits[s] = lit_len[static_cast<std::size_t>(s)];
  }
  for (std::size_t i = 0; i < n; ++i) bw.put(table[data[i]], bits[data[i]]);
  bw.put(lit_code[256], lit_len[256]);
  bw.flush();
  const std::uint32_t adler = libdeflate_adler32(1, data, n);
  put32(out, adler);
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
  if (coder == PngCoder::kHuffman) {
    stream.clear();
    zlib_huffman_only(filtered.data(), filtered.size(), stream);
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
