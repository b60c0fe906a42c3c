// Versioned checkpoint files holding one StateDict (any number of networks, optimiser states
// and named scalars/integers under name prefixes).
//
// Layout: one ASCII line "MFCKPT <version> <header bytes> <header xxh64 hex>\n", then the JSON
// header {"format", "version", "tensors": [{"name", "dtype": "f32", "shape", "offset", "bytes",
// "xxh64"}], "scalars": {name: {"value", "bits"}}, "integers": {name: int}, "payload_bytes"},
// then the little-endian float32 payload. Scalars round-trip through their IEEE bit pattern.
// Writes are atomic: temp file in the same directory, fsync, rename, fsync of the directory.
#pragma once

#include <string>

#include "operators/nn/state_dict.h"
#include "operators/nn/status.h"

namespace mf::nn {

inline constexpr int kCheckpointVersion = 1;

Status write_checkpoint(const std::string& path, const StateDict& dict);
// Reads and verifies (version, header and per-tensor checksums, sizes); errors name the file
// and, where one is at fault, the tensor. On success out.source = path.
Status read_checkpoint(const std::string& path, StateDict& out);

}  // namespace mf::nn
