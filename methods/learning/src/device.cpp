#include "calibench/learning/device.hpp"

#include "calibench/core/error.hpp"

namespace calibench::learning {

torch::Device select_device(const std::string& setting) {
  if (setting == "auto") {
    return torch::cuda::is_available() ? torch::Device(torch::kCUDA, 0)
                                       : torch::Device(torch::kCPU);
  }
  if (setting == "cpu") return torch::Device(torch::kCPU);
  if (setting == "cuda" || setting.rfind("cuda:", 0) == 0) {
    if (!torch::cuda::is_available()) {
      throw ConfigError("device '" + setting +
                        "': this LibTorch has no usable CUDA device (use 'cpu' or 'auto')");
    }
    int index = 0;
    if (setting.size() > 5) {
      try {
        index = std::stoi(setting.substr(5));
      } catch (const std::exception&) {
        throw ConfigError("device '" + setting + "': expected cuda:N with a number N");
      }
    }
    if (index < 0 || static_cast<std::size_t>(index) >= torch::cuda::device_count()) {
      throw ConfigError("device '" + setting + "': only " +
                        std::to_string(torch::cuda::device_count()) + " CUDA device(s)");
    }
    return torch::Device(torch::kCUDA, static_cast<c10::DeviceIndex>(index));
  }
  throw ConfigError("device '" + setting + "': expected cpu, cuda, cuda:N or auto");
}

void set_torch_threads(int threads) {
  if (threads > 0) torch::set_num_threads(threads);
}

}  // namespace calibench::learning
