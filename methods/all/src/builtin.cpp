#include "calibench/methods/builtin.hpp"

#include <mutex>

// Each method module declares its own register function in its public header.
// (Add one include and one call per method module.)

namespace calibench::methods {

void register_builtin_methods() {
  static std::once_flag once;
  std::call_once(once, [] {});
}

}  // namespace calibench::methods
