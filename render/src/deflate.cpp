#include "deflate.hpp"

#include <algorithm>
#include <array>
#include <cstring>
#include <memory>
#include <utility>

#include <fmt/format.h>

#include "calibench/core/error.hpp"

namespace calibench::render {

namespace detail {

namespace {
struct CompressorDeleter {
  void operator()(libdeflate_compressor* c) const { libdeflate_free_compressor(c); }
};
}  // namespace

libdeflate_compressor* thread_compressor() {
  thread_local std::unique_ptr<libdeflate_compressor, CompressorDeleter> c(
      libdeflate_alloc_compressor(1));
  if (!c) throw Error("libdeflate_alloc_compressor failed (out of memory?)");
  return c.get();
}

}  // namespace detail

namespace {

/// LSB-first bit output, as deflate packs its bits, into a buffer sized beforehand with 8
/// bytes to spare: each put stores the whole 64-bit accumulator and moves on by the bytes it
/// completed, without a branch (the branch on a full word mispredicts on Huffman codes of
/// varying length).
class BitSink {
 public:
  explicit BitSink(unsigned char* p) : p_(p) {}
  void put(std::uint32_t bits, int n) {  // n <= 32, bits < 2^n
    acc_ |= static_cast<std::uint64_t>(bits) << count_;
    count_ += n;  // at most 7 + 32
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    std::memcpy(p_, &acc_, 8);
#else
    for (int b = 0; b < 8; ++b) p_[b] = static_cast<unsigned char>(acc_ >> (8 * b));
#endif
    const int bytes = count_ >> 3;
    p_ += bytes;
    acc_ >>= 8 * bytes;
    count_ &= 7;
  }
  /// Pads to a byte boundary; returns the end of the output.
  unsigned char* flush() {
    if (count_ > 0) *p_++ = static_cast<unsigned char>(acc_);
    acc_ = 0;
    count_ = 0;
    return p_;
  }

 private:
  unsigned char* p_;
  std::uint64_t acc_ = 0;
  int count_ = 0;
};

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

// Deflate's length symbols 257..285 and distance symbols 0..29 (RFC 1951, 3.2.5).
constexpr int kLengthBase[29] = {3,  4,  5,  6,  7,  8,  9,  10, 11,  13,  15,  17,  19,  23, 27,
                                 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258};
constexpr int kLengthExtra[29] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                  2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
constexpr int kDistanceBase[30] = {1,    2,    3,    4,    5,    7,    9,    13,    17,    25,
                                   33,   49,   65,   97,   129,  193,  257,  385,   513,   769,
                                   1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577};
constexpr int kDistanceExtra[30] = {0, 0, 0, 0, 1, 1, 2, 2,  3,  3,  4,  4,  5,  5,  6,
                                    6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13};
constexpr int kMinMatch = 4, kMaxMatch = 258, kMaxDistance = 32768;

/// Per match length 3..258: its symbol's index (0..28, symbol 257 + index), the number of
/// extra bits and their value.
struct LengthTable {
  std::array<std::uint8_t, kMaxMatch + 1> code{}, extra{};
  std::array<std::uint8_t, kMaxMatch + 1> value{};
  LengthTable() {
    for (int len = 3; len <= kMaxMatch; ++len) {
      int c = 28;
      while (kLengthBase[c] > len) --c;
      code[static_cast<std::size_t>(len)] = static_cast<std::uint8_t>(c);
      extra[static_cast<std::size_t>(len)] = static_cast<std::uint8_t>(kLengthExtra[c]);
      value[static_cast<std::size_t>(len)] = static_cast<std::uint8_t>(len - kLengthBase[c]);
    }
  }
};
const LengthTable& length_table() {
  static const LengthTable t;
  return t;
}

/// How many bytes of a and b agree, from the 4 known to agree, up to `limit`.
inline std::size_t match_length(const unsigned char* a, const unsigned char* b, std::size_t limit) {
  std::size_t len = 4;
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  for (; len + 8 <= limit; len += 8) {
    std::uint64_t x, y;
    std::memcpy(&x, a + len, 8);
    std::memcpy(&y, b + len, 8);
    if (x != y) return len + (static_cast<std::size_t>(__builtin_ctzll(x ^ y)) >> 3);
  }
#endif
  while (len < limit && a[len] == b[len]) ++len;
  return len;
}

int distance_code(std::uint32_t d) {
  int c = 29;
  while (static_cast<std::uint32_t>(kDistanceBase[c]) > d) --c;
  return c;
}

/// Writes a dynamic-Huffman block header (BFINAL set) for the literal/length code lengths
/// `lit` (257 or more) and distance code lengths `dist` (1 or more): the code lengths coded
/// by the code-length alphabet, runs of zeros as symbols 17 and 18.
void put_dynamic_header(BitSink& bw, const std::vector<int>& lit, const std::vector<int>& dist) {
  std::vector<int> all(lit.begin(), lit.end());
  all.insert(all.end(), dist.begin(), dist.end());
  struct Item {
    int symbol, extra_bits, extra;
  };
  std::vector<Item> items;
  for (std::size_t i = 0; i < all.size();) {
    if (all[i] == 0) {
      std::size_t run = 1;
      while (i + run < all.size() && all[i + run] == 0 && run < 138) ++run;
      if (run >= 11) {
        items.push_back({18, 7, static_cast<int>(run) - 11});
        i += run;
        continue;
      }
      if (run >= 3) {
        items.push_back({17, 3, static_cast<int>(run) - 3});
        i += run;
        continue;
      }
    }
    items.push_back({all[i], 0, 0});
    ++i;
  }
  std::vector<std::uint64_t> cl_freq(19, 0);
  for (const Item& it : items) ++cl_freq[static_cast<std::size_t>(it.symbol)];
  const std::vector<int> cl_len = huffman_code_lengths(cl_freq, 7);
  const std::vector<std::uint32_t> cl_code = canonical_codes(cl_len);
  static const int kOrder[19] = {16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15};
  int hclen = 19;
  while (hclen > 4 && cl_len[static_cast<std::size_t>(kOrder[hclen - 1])] == 0) --hclen;
  bw.put(1, 1);  // BFINAL
  bw.put(2, 2);  // dynamic Huffman codes
  bw.put(static_cast<std::uint32_t>(lit.size() - 257), 5);
  bw.put(static_cast<std::uint32_t>(dist.size() - 1), 5);
  bw.put(static_cast<std::uint32_t>(hclen - 4), 4);
  for (int i = 0; i < hclen; ++i)
    bw.put(static_cast<std::uint32_t>(cl_len[static_cast<std::size_t>(kOrder[i])]), 3);
  for (const Item& it : items) {
    const std::size_t s = static_cast<std::size_t>(it.symbol);
    bw.put(cl_code[s], cl_len[s]);
    if (it.extra_bits > 0) bw.put(static_cast<std::uint32_t>(it.extra), it.extra_bits);
  }
}

/// The code lengths of symbols [0, used) with at least `min_count` entries, trailing unused
/// ones dropped.
std::vector<int> trimmed(std::vector<int> len, std::size_t min_count) {
  while (len.size() > min_count && len.back() == 0) len.pop_back();
  return len;
}

/// The zlib header, and room for a block of `body_bits` bits after its header, the end of the
/// output returned by `finish`.
struct ZlibOutput {
  std::string& out;
  std::size_t start;
  explicit ZlibOutput(std::string& o, std::uint64_t body_bits) : out(o), start(o.size()) {
    // Header bound: 14 + 19 * 3 bits, and at most 7 + 7 bits per code length (316 of them).
    const std::size_t bound = 2 + 600 + static_cast<std::size_t>(body_bits / 8) + 16;
    out.resize(start + bound);
    out[start] = static_cast<char>(0x78);      // deflate, 32 KiB window
    out[start + 1] = static_cast<char>(0x01);  // fastest; (0x7801 % 31) == 0
  }
  unsigned char* body() { return reinterpret_cast<unsigned char*>(&out[start + 2]); }
  void finish(unsigned char* end, const unsigned char* data, std::size_t n) {
    const std::uint32_t adler = libdeflate_adler32(1, data, n);
    std::size_t size = static_cast<std::size_t>(end - reinterpret_cast<unsigned char*>(&out[0]));
    out.resize(size + 4);
    for (int i = 0; i < 4; ++i) out[size + i] = static_cast<char>(adler >> (24 - 8 * i));
  }
};

}  // namespace

std::vector<int> huffman_code_lengths(const std::vector<std::uint64_t>& freq, int max_len) {
  // The used symbols by frequency (then symbol), the rarest first.
  std::vector<int> sym;
  for (std::size_t i = 0; i < freq.size(); ++i)
    if (freq[i] > 0) sym.push_back(static_cast<int>(i));
  std::vector<int> len(freq.size(), 0);
  const int L = static_cast<int>(sym.size());
  if (L == 0) return len;
  if (L == 1) {  // one symbol still needs a one-bit code
    len[static_cast<std::size_t>(sym[0])] = 1;
    return len;
  }
  std::sort(sym.begin(), sym.end(), [&](int a, int b) {
    const std::uint64_t fa = freq[static_cast<std::size_t>(a)],
                        fb = freq[static_cast<std::size_t>(b)];
    return fa != fb ? fa < fb : a < b;
  });
  // Huffman's tree by two queues: the sorted leaves 0 .. L-1, and the internal nodes L .. 2L-2,
  // which are made in order of weight. Then each node's depth from its parent's.
  std::vector<std::uint64_t> weight(static_cast<std::size_t>(2 * L - 1));
  std::vector<int> parent(static_cast<std::size_t>(2 * L - 1), 0);
  for (int i = 0; i < L; ++i)
    weight[static_cast<std::size_t>(i)] =
        freq[static_cast<std::size_t>(sym[static_cast<std::size_t>(i)])];
  int leaf = 0, inner = L;
  const auto take = [&](int made) {
    if (leaf < L && (inner >= made || weight[static_cast<std::size_t>(leaf)] <=
                                          weight[static_cast<std::size_t>(inner)]))
      return leaf++;
    return inner++;
  };
  for (int made = L; made < 2 * L - 1; ++made) {
    const int a = take(made), b = take(made);
    weight[static_cast<std::size_t>(made)] =
        weight[static_cast<std::size_t>(a)] + weight[static_cast<std::size_t>(b)];
    parent[static_cast<std::size_t>(a)] = parent[static_cast<std::size_t>(b)] = made;
  }
  // Depths from the root down, clamped at max_len, counted per length for the leaves; as in
  // zlib's gen_bitlen, every clamped node (leaf or inner) counts as an overflow.
  std::vector<int> depth(static_cast<std::size_t>(2 * L - 1), 0);
  std::vector<int> count(static_cast<std::size_t>(std::max(max_len, 1)) + 1, 0);
  int overflow = 0;
  for (int n = 2 * L - 3; n >= 0; --n) {
    int d = depth[static_cast<std::size_t>(parent[static_cast<std::size_t>(n)])] + 1;
    if (d > max_len) {
      d = max_len;
      ++overflow;
    }
    depth[static_cast<std::size_t>(n)] = d;
    if (n < L) ++count[static_cast<std::size_t>(d)];
  }
  // Codes beyond max_len moved up as zlib does (each step takes a leaf from a shorter length
  // down one level, making room for two at max_len): the code stays complete (Kraft sum
  // exactly 1, which zlib's inflate requires).
  while (overflow > 0) {
    int bits = max_len - 1;
    while (count[static_cast<std::size_t>(bits)] == 0) --bits;
    --count[static_cast<std::size_t>(bits)];
    count[static_cast<std::size_t>(bits) + 1] += 2;
    --count[static_cast<std::size_t>(max_len)];
    overflow -= 2;
  }
  // The longest codes to the rarest symbols.
  int i = 0;
  for (int l = max_len; l >= 1; --l)
    for (int c = 0; c < count[static_cast<std::size_t>(l)]; ++c)
      len[static_cast<std::size_t>(sym[static_cast<std::size_t>(i++)])] = l;
  return len;
}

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
  const std::vector<int> lit_len = huffman_code_lengths(freq, 15);
  const std::vector<std::uint32_t> lit_code = canonical_codes(lit_len);
  std::uint64_t body_bits = 0;
  for (std::size_t s = 0; s < 257; ++s)
    body_bits += freq[s] * static_cast<std::uint64_t>(lit_len[s]);
  ZlibOutput z(out, body_bits);
  BitSink bw(z.body());
  // One distance code (length 1, never used): zlib's convention for a block of literals.
  put_dynamic_header(bw, lit_len, {1});
  std::uint32_t table[256];
  int bits[256];
  for (int s = 0; s < 256; ++s) {
    table[s] = lit_code[static_cast<std::size_t>(s)];
    bits[s] = lit_len[static_cast<std::size_t>(s)];
  }
  for (std::size_t i = 0; i < n; ++i) bw.put(table[data[i]], bits[data[i]]);
  bw.put(lit_code[256], lit_len[256]);
  z.finish(bw.flush(), data, n);
}

void zlib_fixed_distances(const unsigned char* data, std::size_t n,
                          const std::vector<std::uint32_t>& distances, std::string& out) {
  constexpr std::size_t kMaxCandidates = 16;
  const std::size_t nc = distances.size();
  if (nc > kMaxCandidates)
    throw Error(
        fmt::format("zlib_fixed_distances: {} distances, at most {} allowed", nc, kMaxCandidates));
  for (const std::uint32_t d : distances)
    if (d < 1 || d > static_cast<std::uint32_t>(kMaxDistance))
      throw Error(
          fmt::format("zlib_fixed_distances: distance {} outside 1 .. {}", d, kMaxDistance));
  const LengthTable& lt = length_table();
  // Parse: a token per literal (its byte) or match (bit 31, the distance's index in bits
  // 24..27, the length in the low bits).
  thread_local std::vector<std::uint32_t> tokens;
  tokens.clear();
  tokens.reserve(n / 2 + 16);
  std::vector<std::uint64_t> lit_freq(286, 0);
  std::array<std::uint64_t, kMaxCandidates> matches{};
  std::uint64_t length_extra_bits = 0;
  std::size_t i = 0;
  const std::size_t last = n >= static_cast<std::size_t>(kMinMatch) ? n - kMinMatch + 1 : 0;
  while (i < last) {
    std::uint32_t cur;
    std::memcpy(&cur, data + i, 4);
    std::size_t best = 0, best_c = 0;
    const std::size_t limit = std::min<std::size_t>(kMaxMatch, n - i);
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t d = distances[c];
      if (d > i) continue;
      const unsigned char* src = data + i - d;
      std::uint32_t prev;
      std::memcpy(&prev, src, 4);
      if (prev != cur) continue;
      const std::size_t len = match_length(data + i, src, limit);
      if (len > best) {
        best = len;
        best_c = c;
        if (len == limit) break;
      }
    }
    if (best > 0) {
      tokens.push_back(0x80000000u | static_cast<std::uint32_t>(best_c) << 24 |
                       static_cast<std::uint32_t>(best));
      ++lit_freq[257 + lt.code[best]];
      ++matches[best_c];
      length_extra_bits += lt.extra[best];
      i += best;
    } else {
      tokens.push_back(data[i]);
      ++lit_freq[data[i]];
      ++i;
    }
  }
  for (; i < n; ++i) {
    tokens.push_back(data[i]);
    ++lit_freq[data[i]];
  }
  lit_freq[256] = 1;  // end of block

  // The codes.
  std::vector<std::uint64_t> dist_freq(30, 0);
  std::array<int, kMaxCandidates> dist_sym{};
  for (std::size_t c = 0; c < nc; ++c) {
    dist_sym[c] = distance_code(distances[c]);
    dist_freq[static_cast<std::size_t>(dist_sym[c])] += matches[c];
  }
  const std::vector<int> lit_len = trimmed(huffman_code_lengths(lit_freq, 15), 257);
  std::vector<int> dist_len = trimmed(huffman_code_lengths(dist_freq, 15), 1);
  if (dist_len[0] == 0 && dist_len.size() == 1) dist_len[0] = 1;  // no matches: one unused code
  const std::vector<std::uint32_t> lit_code = canonical_codes(lit_len);
  const std::vector<std::uint32_t> dist_code = canonical_codes(dist_len);
  // Each distance's code and extra bits as one bit string.
  std::array<std::uint32_t, kMaxCandidates> dist_bits{};
  std::array<int, kMaxCandidates> dist_nbits{};
  std::uint64_t body_bits = length_extra_bits;
  for (std::size_t c = 0; c < nc; ++c) {
    const std::size_t s = static_cast<std::size_t>(dist_sym[c]);
    const int extra = kDistanceExtra[s];
    if (matches[c] == 0) continue;
    dist_bits[c] = dist_code[s] | (static_cast<std::uint32_t>(distances[c]) - kDistanceBase[s])
                                      << dist_len[s];
    dist_nbits[c] = dist_len[s] + extra;
    body_bits += matches[c] * static_cast<std::uint64_t>(dist_nbits[c]);
  }
  for (std::size_t s = 0; s < lit_len.size(); ++s)
    body_bits += lit_freq[s] * static_cast<std::uint64_t>(lit_len[s]);

  ZlibOutput z(out, body_bits);
  BitSink bw(z.body());
  put_dynamic_header(bw, lit_len, dist_len);
  std::uint32_t lit_table[286] = {};
  int lit_nbits[286] = {};
  for (std::size_t s = 0; s < lit_len.size(); ++s) {
    lit_table[s] = lit_code[s];
    lit_nbits[s] = lit_len[s];
  }
  // Each length's symbol and extra bits as one bit string.
  std::array<std::uint32_t, kMaxMatch + 1> len_bits{};
  std::array<int, kMaxMatch + 1> len_nbits{};
  for (int len = kMinMatch; len <= kMaxMatch; ++len) {
    const std::size_t L = static_cast<std::size_t>(len);
    const std::size_t s = 257 + lt.code[L];
    len_bits[L] = lit_table[s] | static_cast<std::uint32_t>(lt.value[L]) << lit_nbits[s];
    len_nbits[L] = lit_nbits[s] + lt.extra[L];
  }
  for (const std::uint32_t t : tokens) {
    if (t < 256) {
      bw.put(lit_table[t], lit_nbits[t]);
    } else {
      const std::size_t len = t & 0xFFFFu, c = (t >> 24) & 0xFu;
      bw.put(len_bits[len], len_nbits[len]);
      bw.put(dist_bits[c], dist_nbits[c]);
    }
  }
  bw.put(lit_code[256], lit_len[256]);
  z.finish(bw.flush(), data, n);
}

}  // namespace calibench::render
