// A shared library without the plugin entry.
#include "graph/plugin_api.h"

extern "C" MF_PLUGIN_EXPORT int mf_not_a_plugin(void) {
  return 42;
}
