#include "operators/nn/simd.h"

#include <hwy/targets.h>

#include <cctype>

#include "operators/nn/gemm_kernels.h"

namespace mf::nn::simd {

namespace {

// Supported by the CPU and compiled into the kernels. Read once, before use() can restrict
// hwy::SupportedTargets (use() calls this first).
int64_t unrestricted() {
  static const int64_t all = hwy::SupportedTargets() & kernels::compiled_targets();
  return all;
}

std::string upper(std::string_view s) {
  std::string u(s);
  for (char& c : u) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return u;
}

std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

int64_t restriction = 0;  // the one target use() chose, or 0

}  // namespace

std::string target() {
  return hwy::TargetName(kernels::chosen_target());
}

std::vector<std::string> available() {
  std::vector<std::string> names;
  const int64_t all = unrestricted();
  // Better targets have lower bits.
  for (int64_t t = all; t != 0; t &= t - 1) names.push_back(hwy::TargetName(t & ~(t - 1)));
  return names;
}

Status use(std::string_view name) {
  const std::string want = upper(name);
  if (want == "BEST") {
    restriction = 0;
    hwy::SetSupportedTargetsForTest(0);
    return ok_status();
  }
  const int64_t all = unrestricted();
  for (int64_t t = all; t != 0; t &= t - 1) {
    const int64_t bit = t & ~(t - 1);
    if (want == hwy::TargetName(bit)) {
      restriction = bit;
      hwy::SetSupportedTargetsForTest(bit);
      return ok_status();
    }
  }
  return Status::error("SIMD target '" + std::string(name) + "' is not available here (best, " +
                       joined(available()) + ")");
}

std::string describe() {
  return target() + (restriction != 0 ? " (restricted; available: " : " (available: ") +
         joined(available()) + ")";
}

}  // namespace mf::nn::simd
