// libFuzzer target: the checkpoint reader (tools/train/checkpoint.h, parse_checkpoint).
//
// The file format carries checksums (of the header, and of each tensor in the header), which
// random mutation almost never matches, so most inputs would stop at the first check. The first
// input byte therefore picks a mode: odd, the rest is read as it is (the framing, magic, lengths
// and checksum checks); even, the harness first repairs the checksums (checksum_repair.h), so that
// the header's JSON, shapes, offsets, dtypes and the finiteness check are reached. Every input
// must give a StateDict or an error naming the file: never a crash, an uncaught exception or an
// allocation the file's own bytes do not back.
#include <cstddef>
#include <cstdint>
#include <string>

#include "tests/fuzz/checksum_repair.h"
#include "tools/train/checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if ((data[0] & 1) == 0) bytes = mf::fuzz::repair_checksums(bytes);
  auto r = mf::train::parse_checkpoint(bytes, "<fuzz>");
  if (r.ok()) {
    // What a resume does next: walk every entry.
    size_t n = 0;
    for (const auto& [name, t] : r.value().tensors) n += name.size() + t.bytes();
    (void)n;
  }
  return 0;
}
