// The plugin boundary: one extern "C" entry, mf_plugin_descriptor(), returning a size-stamped
// descriptor. Plugins include this header and write
//
//   mf::Status register_mine(mf::Registry& registry, const mf::PluginOwner* owner) { ... }
//   MF_PLUGIN("mine", "1.0.0", register_mine)
//
// Everything the register function adds must be named "mine.<something>". No exception crosses
// the boundary: the generated entry catches everything and reports it as an error string.
// See docs/plugins.md for the refusal rules.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <string>

#include "base/status.h"
#include "graph/registry.h"

// Version of the descriptor and the register-function signature. A loader accepts a plugin whose
// major equals its own and whose minor is not newer than its own.
#define MF_PLUGIN_ABI_MAJOR 1
#define MF_PLUGIN_ABI_MINOR 0

// Version of the C++ ABI of the core (layouts and virtual tables of the public graph/ types a
// plugin uses: Registry, Operator, Resource, contexts, Tensor, StateDict...). Bump it whenever
// such a layout changes; it is part of the build id, so every plugin must then be rebuilt.
#define MF_CORE_ABI_VERSION \
  4  // 3: ResourceContract::memory, static_env_shape; 4: MemoryPart::saved

#define MF_PLUGIN_STR_(x) #x
#define MF_PLUGIN_STR(x) MF_PLUGIN_STR_(x)

#if defined(__clang__)
#define MF_PLUGIN_COMPILER_ID                                                                   \
  "clang-" MF_PLUGIN_STR(__clang_major__) "." MF_PLUGIN_STR(__clang_minor__) "." MF_PLUGIN_STR( \
      __clang_patchlevel__)
#elif defined(__GNUC__)
#define MF_PLUGIN_COMPILER_ID                                                         \
  "gcc-" MF_PLUGIN_STR(__GNUC__) "." MF_PLUGIN_STR(__GNUC_MINOR__) "." MF_PLUGIN_STR( \
      __GNUC_PATCHLEVEL__)
#else
#define MF_PLUGIN_COMPILER_ID "unknown-compiler"
#endif

#if defined(_GLIBCXX_DEBUG)
#define MF_PLUGIN_STDLIB_DEBUG "-debug"
#else
#define MF_PLUGIN_STDLIB_DEBUG ""
#endif

#if defined(__GLIBCXX__)
#define MF_PLUGIN_STDLIB_ID                                                                 \
  "libstdc++-" MF_PLUGIN_STR(__GLIBCXX__) "-cxx11abi" MF_PLUGIN_STR(_GLIBCXX_USE_CXX11_ABI) \
      MF_PLUGIN_STDLIB_DEBUG
#elif defined(_LIBCPP_VERSION)
#define MF_PLUGIN_STDLIB_ID \
  "libc++-" MF_PLUGIN_STR(_LIBCPP_VERSION) "-abi" MF_PLUGIN_STR(_LIBCPP_ABI_VERSION)
#else
#define MF_PLUGIN_STDLIB_ID "unknown-stdlib"
#endif

// Identifies the toolchain and the core ABI, not the plugin's own build: a plugin rebuilt from
// new sources with the same toolchain keeps the same build id and still loads.
// Example: "gcc-12.2.0;libstdc++-20220819-cxx11abi1;core-abi=1".
#define MF_PLUGIN_BUILD_ID \
  MF_PLUGIN_COMPILER_ID ";" MF_PLUGIN_STDLIB_ID ";core-abi=" MF_PLUGIN_STR(MF_CORE_ABI_VERSION)

#define MF_PLUGIN_EXPORT __attribute__((visibility("default")))

// Name of the entry symbol the loader looks up.
#define MF_PLUGIN_ENTRY_NAME "mf_plugin_descriptor"

extern "C" {

// Writes a message (truncated, always NUL-terminated) into err and returns non-zero on failure.
typedef int (*MfPluginRegisterFn)(mf::Registry* registry, const mf::PluginOwner* owner, char* err,
                                  size_t err_len);

// ABI 1.0. Fields are only ever appended (minor bump); the loader reads a field only when
// struct_size covers it.
struct MfPluginDescriptor {
  uint32_t struct_size;  // sizeof(MfPluginDescriptor) as the plugin was compiled
  uint32_t abi_major;    // MF_PLUGIN_ABI_MAJOR
  uint32_t abi_minor;    // MF_PLUGIN_ABI_MINOR
  const char* name;      // lower_snake; prefix of every registered name
  const char* version;   // the plugin's own version, free text ("1.2.0")
  const char* build_id;  // MF_PLUGIN_BUILD_ID as the plugin was compiled
  MfPluginRegisterFn register_fn;
};

typedef const MfPluginDescriptor* (*MfPluginEntryFn)(void);

}  // extern "C"

namespace mf {

using PluginRegisterFunction = Status (*)(Registry& registry, const PluginOwner* owner);

namespace plugin_detail {

inline void write_error(char* err, size_t err_len, const std::string& message) {
  if (err == nullptr || err_len == 0) return;
  std::snprintf(err, err_len, "%s", message.c_str());
}

// Runs the plugin's register function; no exception leaves it.
inline int invoke_register(PluginRegisterFunction fn, Registry* registry, const PluginOwner* owner,
                           char* err, size_t err_len) noexcept {
  try {
    if (registry == nullptr) {
      write_error(err, err_len, "no registry given");
      return 1;
    }
    Status s = fn(*registry, owner);
    if (s.ok()) return 0;
    write_error(err, err_len, s.message());
    return 1;
  } catch (const std::exception& e) {
    write_error(err, err_len, std::string("exception in register function: ") + e.what());
  } catch (...) {
    write_error(err, err_len, "unknown exception in register function");
  }
  return 1;
}

}  // namespace plugin_detail
}  // namespace mf

// Defines the plugin entry. name and version are string literals; register_function has the
// signature mf::Status(mf::Registry&, const mf::PluginOwner*). Use once per plugin library.
#define MF_PLUGIN(name, version, register_function)                                             \
  static int mf_plugin_register_trampoline_(::mf::Registry* registry,                           \
                                            const ::mf::PluginOwner* owner, char* err,          \
                                            size_t err_len) noexcept {                          \
    return ::mf::plugin_detail::invoke_register(&(register_function), registry, owner, err,     \
                                                err_len);                                       \
  }                                                                                             \
  extern "C" MF_PLUGIN_EXPORT const ::MfPluginDescriptor* mf_plugin_descriptor(void) noexcept { \
    static const ::MfPluginDescriptor descriptor = {                                            \
        static_cast<uint32_t>(sizeof(::MfPluginDescriptor)),                                    \
        MF_PLUGIN_ABI_MAJOR,                                                                    \
        MF_PLUGIN_ABI_MINOR,                                                                    \
        name,                                                                                   \
        version,                                                                                \
        MF_PLUGIN_BUILD_ID,                                                                     \
        &mf_plugin_register_trampoline_};                                                       \
    return &descriptor;                                                                         \
  }
