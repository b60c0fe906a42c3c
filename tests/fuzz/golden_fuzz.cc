// libFuzzer target: the golden-case reader (operators/env/golden.h, parse_golden) and, for a case
// it accepts, its replay through SimpleSpread, as `marlflow env check` does. Seeds: the recorded
// PettingZoo cases of ../shared/golden. Every input must give a case or an error naming the
// place (file and JSON pointer): never a crash, an uncaught exception or a hang.
#include <cstddef>
#include <cstdint>
#include <string>

#include "operators/env/golden.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  mf::env::GoldenCase c;
  if (!mf::env::parse_golden(text, "<fuzz>", &c).empty()) return 0;
  (void)mf::env::replay(c);
  return 0;
}
