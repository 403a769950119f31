#include "calibench/methods/builtin.hpp"

#include <mutex>

// Each method module declares its own register function in its public header.
// (Add one include and one call per method module.)
#if CALIBENCH_HAVE_REFERENCE
#include "calibench/methods/reference.hpp"
#endif
#if CALIBENCH_HAVE_REGNET
#include "calibench/regnet/regnet.hpp"
#endif
#if CALIBENCH_HAVE_CALIBNET
#include "calibench/calibnet/calibnet.hpp"
#endif
#if CALIBENCH_HAVE_LCCNET
#include "calibench/lccnet/lccnet.hpp"
#endif
#if CALIBENCH_HAVE_CALIB_ANYTHING
#include "calibench/calib_anything/calib_anything.hpp"
#endif
#if CALIBENCH_HAVE_EXTERNAL
#include "calibench/external/external.hpp"
#endif
#if CALIBENCH_HAVE_EDGES
#include "calibench/edges/edges.hpp"
#endif
#if CALIBENCH_HAVE_MUTUAL_INFO
#include "calibench/mutual_info/mutual_info.hpp"
#endif

namespace calibench::methods {

void register_builtin_methods() {
  static std::once_flag once;
  std::call_once(once, [] {
#if CALIBENCH_HAVE_REFERENCE
    register_reference_methods(MethodRegistry::instance());
#endif
#if CALIBENCH_HAVE_REGNET
    regnet::register_regnet_method(MethodRegistry::instance());
#endif
#if CALIBENCH_HAVE_CALIBNET
    calibnet::register_calibnet_method(MethodRegistry::instance());
#endif
#if CALIBENCH_HAVE_LCCNET
    lccnet::register_lccnet_method(MethodRegistry::instance());
#endif
#if CALIBENCH_HAVE_CALIB_ANYTHING
    calib_anything::register_calib_anything_method(MethodRegistry::instance());
#endif
#if CALIBENCH_HAVE_EXTERNAL
    external::register_external_method(MethodRegistry::instance());
#endif
#if CALIBENCH_HAVE_EDGES
    edges::register_edges_method(MethodRegistry::instance());
#endif
#if CALIBENCH_HAVE_MUTUAL_INFO
    mutual_info::register_mutual_info_method(MethodRegistry::instance());
#endif
  });
}

}  // namespace calibench::methods
