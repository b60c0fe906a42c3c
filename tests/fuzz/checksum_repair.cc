#include "tests/fuzz/checksum_repair.h"

#include <xxhash.h>

#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "base/json_read.h"

namespace mf::fuzz {

namespace {

uint64_t get_u64(const char* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i)
    v |= static_cast<uint64_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}

void put_u64(std::string& out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

std::string hex64(uint64_t v) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

}  // namespace

std::string repair_checksums(const std::string& file) {
  if (file.size() < 24) return file;
  const uint64_t hlen = get_u64(file.data() + 8);
  if (hlen > file.size() - 24) return file;
  std::string header = file.substr(16, hlen);
  const std::string data = file.substr(16 + hlen + 8);
  auto parsed = parse_json(header);
  if (parsed.ok() && parsed.value().is_object()) {
    nlohmann::json h = std::move(parsed).value();
    auto tensors = h.find("tensors");
    if (tensors != h.end() && tensors->is_array()) {
      for (auto& t : *tensors) {
        if (!t.is_object()) continue;
        auto off = t.find("offset"), n = t.find("bytes");
        if (off == t.end() || n == t.end() || !off->is_number_unsigned() ||
            !n->is_number_unsigned())
          continue;
        const uint64_t o = off->get<uint64_t>(), b = n->get<uint64_t>();
        if (o > data.size() || b > data.size() - o) continue;
        t["xxh64"] = hex64(XXH64(data.data() + o, b, 0));
      }
      header = h.dump();
    }
  }
  std::string out = file.substr(0, 8);
  put_u64(out, header.size());
  out += header;
  put_u64(out, XXH64(header.data(), header.size(), 0));
  out += data;
  return out;
}

}  // namespace mf::fuzz
