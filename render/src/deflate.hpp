#pragma once
// The deflate coder of the ground-truth writers (exr.cpp, png.cpp): libdeflate, several times
// faster than zlib at the same level.
#include <libdeflate.h>

namespace calibench::render::detail {

/// This thread's libdeflate compressor at level 1 (allocating one costs about as much as
/// compressing a block, so each thread keeps its own).
libdeflate_compressor* thread_compressor();

}  // namespace calibench::render::detail
