// Test plugin "test_unprefixed": registers test_unprefixed.ok and then other.scale, which the
// loader must refuse (and publish nothing).
#include "graph/plugin_api.h"

namespace {

class Noop : public mf::Operator {
 public:
  mf::Status open(mf::OpenContext&) override { return mf::Status(); }
  mf::Status process(mf::ProcessContext&) override { return mf::Status(); }
};

mf::OperatorContract contract(std::string name) {
  mf::OperatorContract c;
  c.name = std::move(name);
  c.outputs = {{"y", "scalar.f64", {}, "", false}};
  return c;
}

mf::Status register_unprefixed(mf::Registry& registry, const mf::PluginOwner* owner) {
  MF_RETURN_IF_ERROR(registry.add_operator(contract("test_unprefixed.ok"),
                                           mf::operator_factory_of<Noop>(), owner));
  return registry.add_operator(contract(MF_TEST_BAD_NAME), mf::operator_factory_of<Noop>(), owner);
}

}  // namespace

MF_PLUGIN("test_unprefixed", "0.1.0", register_unprefixed)
