#pragma once
// Device selection from a setting string, so the same code runs on Debian's CPU LibTorch and
// on an official CUDA build.
#include <string>

#include <torch/torch.h>

namespace calibench::learning {

/// "cpu", "cuda", "cuda:N" or "auto" (CUDA when torch::cuda::is_available(), else CPU).
/// Throws ConfigError for an unknown string or a CUDA request without CUDA.
torch::Device select_device(const std::string& setting);

/// Set LibTorch's intra-op thread count when threads > 0 (0 leaves LibTorch's default).
void set_torch_threads(int threads);

}  // namespace calibench::learning
