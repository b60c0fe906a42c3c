// For the checkpoint fuzzers: makes a mutated checkpoint's checksums match its bytes again, so
// that mutations reach what the reader checks after them.
#pragma once

#include <string>

namespace mf::fuzz {

// `file` with the header checksum recomputed and, when the header is a JSON object whose
// "tensors" entries have an offset and byte count inside the data section, each tensor's "xxh64"
// set to the checksum of those bytes (the header is then written again by nlohmann-json, its
// length updated). Input too short to hold a header is returned as it is.
std::string repair_checksums(const std::string& file);

}  // namespace mf::fuzz
