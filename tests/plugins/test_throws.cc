// Test plugin "test_throws": its register function throws; the entry must turn that into an
// error message (no exception crosses the boundary).
#include <stdexcept>

#include "graph/plugin_api.h"

namespace {
mf::Status register_throws(mf::Registry&, const mf::PluginOwner*) {
  throw std::runtime_error("boom from test_throws");
}
}  // namespace

MF_PLUGIN("test_throws", "0.1.0", register_throws)
