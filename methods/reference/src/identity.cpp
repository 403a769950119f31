#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/yaml_reader.hpp"
#include "calibench/methods/reference.hpp"

namespace calibench::methods {

namespace {

class IdentityMethod final : public Method {
 public:
  std::string name() const override { return "identity"; }
  YAML::Node settings() const override { return YAML::Node(YAML::NodeType::Map); }
  Estimate estimate(const Frame&, const SE3& T_init, const Context&) override {
    Estimate est;
    est.T_est = T_init;
    return est;
  }
};

}  // namespace

std::unique_ptr<Method> create_identity_method(const YAML::Node& config) {
  if (config && !config.IsNull())
    YamlReader("method 'identity'").check_keys(config, "its settings (it takes none)", {});
  return std::make_unique<IdentityMethod>();
}

}  // namespace calibench::methods
