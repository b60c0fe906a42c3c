// A hand-written entry whose descriptor fields come from compile definitions, to build plugins
// the loader must refuse: wrong ABI major, newer ABI minor, wrong build id, short descriptor.
#include "graph/plugin_api.h"

#ifndef MF_TEST_ABI_MAJOR
#define MF_TEST_ABI_MAJOR MF_PLUGIN_ABI_MAJOR
#endif
#ifndef MF_TEST_ABI_MINOR
#define MF_TEST_ABI_MINOR MF_PLUGIN_ABI_MINOR
#endif
#ifdef MF_TEST_WRONG_BUILD_ID
#define MF_TEST_BUILD_ID "gcc-1.0.0;libstdc++-19990101-cxx11abi0;core-abi=0"
#endif
#ifndef MF_TEST_BUILD_ID
#define MF_TEST_BUILD_ID MF_PLUGIN_BUILD_ID
#endif
#ifndef MF_TEST_STRUCT_SIZE
#define MF_TEST_STRUCT_SIZE sizeof(MfPluginDescriptor)
#endif

namespace {
int register_nothing(mf::Registry*, const mf::PluginOwner*, char*, size_t) noexcept {
  return 0;
}
}  // namespace

extern "C" MF_PLUGIN_EXPORT const MfPluginDescriptor* mf_plugin_descriptor(void) noexcept {
  static const MfPluginDescriptor d = {static_cast<uint32_t>(MF_TEST_STRUCT_SIZE),
                                       MF_TEST_ABI_MAJOR,
                                       MF_TEST_ABI_MINOR,
                                       MF_TEST_NAME,
                                       "0.0.1",
                                       MF_TEST_BUILD_ID,
                                       &register_nothing};
  return &d;
}
