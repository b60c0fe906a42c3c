// GoogleTest helpers for diagnostics: assert on JSON pointer and message (header only; include
// from tests, which link GTest).
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "graph/diagnostic.h"

namespace mf::testing {

// Success when some diagnostic has exactly `pointer` and a message containing `message_part`.
inline ::testing::AssertionResult HasDiagnostic(const Diagnostics& ds, const std::string& pointer,
                                                const std::string& message_part) {
  for (const auto& d : ds)
    if (d.pointer == pointer && d.message.find(message_part) != std::string::npos)
      return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "no diagnostic at '" << pointer << "' containing '" << message_part << "'; got:\n"
         << format_diagnostics(ds);
}

// Success when no diagnostic has `pointer`.
inline ::testing::AssertionResult NoDiagnosticAt(const Diagnostics& ds,
                                                 const std::string& pointer) {
  for (const auto& d : ds)
    if (d.pointer == pointer)
      return ::testing::AssertionFailure() << "unexpected diagnostic: " << d.to_string();
  return ::testing::AssertionSuccess();
}

}  // namespace mf::testing
