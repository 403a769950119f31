#pragma once
// libdeflate for the ground-truth writers (exr.cpp, png.cpp), beside calibench's own coders
// (calibench/render/deflate.hpp).
#include <libdeflate.h>

#include "calibench/render/deflate.hpp"

namespace calibench::render::detail {

/// This thread's libdeflate compressor at level 1 (allocating one costs about as much as
/// compressing a block, so each thread keeps its own).
libdeflate_compressor* thread_compressor();

}  // namespace calibench::render::detail
