#include "deflate.hpp"

#include <memory>

#include "calibench/core/error.hpp"

namespace calibench::render::detail {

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

}  // namespace calibench::render::detail
