#pragma once
// The one interface every calibration method implements.
//
// A method takes a Frame (image, scan, camera model), an initial extrinsic T_init and a
// context, and returns an Estimate of T_cam_lidar. Methods never read files or print: weights,
// masks and settings reach them through their configuration, progress through the context.
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "calibench/core/frame.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::methods {

/// Per-call context: a seed for anything random, cooperative cancellation, and the range the
/// initial decalibration was drawn from (methods may size their search from it).
struct Context {
  std::uint64_t seed = 0;
  const std::atomic<bool>* cancel = nullptr;  ///< optional; true asks the method to stop
  double max_rotation_rad = 0.0;              ///< decalibration range of T_init, 0 if unknown
  double max_translation_m = 0.0;
  /// Other frames of the same sequence for methods that optimise jointly over several frames
  /// (optional; empty for single-frame calibration). Each has the same rig as `frame`.
  std::vector<const Frame*> extra_frames;
  /// Folder for the method's own logs (a sweep gives each method entry one beside its
  /// records); empty when there is none. Methods that write no logs ignore it.
  std::string log_dir;
  bool cancelled() const { return cancel != nullptr && cancel->load(); }
};

/// One stage of a multi-stage method (a ladder network, a search phase).
struct StageResult {
  std::string name;
  SE3 T_est = SE3::Identity();
  double seconds = 0.0;
};

/// What happened. A method that cannot produce an answer sets ok = false and a reason; the
/// validator records that as a failure (it never crashes a sweep).
struct Estimate {
  SE3 T_est = SE3::Identity();
  bool ok = true;
  bool converged = true;
  std::string failure_reason;
  int iterations = 0;
  double seconds = 0.0;  ///< wall time of estimate(), filled in by run_method()
  std::vector<StageResult> stages;
  std::map<std::string, double> diagnostics;  ///< method-specific numbers (score, points, ...)
  /// What ran, where a method learns it only at run time (an external worker's handshake:
  /// worker_method, worker_version, worker_protocol). Recorded with the trial and gathered
  /// into the sweep's manifest; empty for built-in methods.
  std::map<std::string, std::string> provenance;
};

class Method {
 public:
  virtual ~Method() = default;
  virtual std::string name() const = 0;
  /// The settings in effect, for provenance (round-trips through the factory).
  virtual YAML::Node settings() const = 0;
  virtual Estimate estimate(const Frame& frame, const SE3& T_init, const Context& context) = 0;
};

/// Creates a method from its YAML configuration. Unknown keys must be rejected with a
/// ConfigError naming the key.
using MethodFactory = std::function<std::unique_ptr<Method>(const YAML::Node& config)>;

/// Registry of methods by name. Built-in methods are registered by register_builtin_methods()
/// in the module that provides them (no static-initialisation tricks, so nothing is dropped
/// by the linker).
class MethodRegistry {
 public:
  static MethodRegistry& instance();
  void add(const std::string& name, const std::string& description, MethodFactory factory);
  bool has(const std::string& name) const;
  /// Throws ConfigError listing the known names when `name` is unknown.
  std::unique_ptr<Method> create(const std::string& name, const YAML::Node& config = {}) const;
  std::vector<std::pair<std::string, std::string>> list() const;

 private:
  std::map<std::string, std::pair<std::string, MethodFactory>> factories_;
};

/// Calls estimate() with timing and exception capture: an exception or a non-finite T_est
/// becomes an Estimate with ok = false and the reason.
Estimate run_method(Method& method, const Frame& frame, const SE3& T_init, const Context& context);

}  // namespace calibench::methods
