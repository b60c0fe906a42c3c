// Checkpoint files: one StateDict in a binary, checksummed, versioned format.
//
//   bytes 0..7    magic "MFCKPT01"
//   bytes 8..15   header length H (u64 little-endian)
//   H bytes       header: JSON {"format": "marlflow-checkpoint", "version": 1,
//                 "tensors": [{"name", "dtype" ("f32"|"i32"), "shape", "offset", "bytes",
//                 "xxh64"}], "scalars": {name: u64 bit pattern}, "ints": {...}, "strings": {...},
//                 "data_bytes": D}
//   8 bytes       xxh64 of the header bytes (u64 little-endian)
//   D bytes       tensor data, raw little-endian, each tensor at its offset (64-byte aligned)
//
// Reading refuses a wrong magic/version, a truncated file, a bad header or tensor checksum, and a
// data section out of the writer's layout (tensors in order at 64-byte boundaries, zero padding,
// nothing after the last), with a message naming the file. Writing is atomic: a temp file in the
// same directory, fsync, rename over the target, fsync of the directory.
#pragma once

#include <span>
#include <string>
#include <string_view>

#include "base/state_dict.h"
#include "base/status.h"

namespace mf::train {

inline constexpr int kCheckpointVersion = 1;

Status write_checkpoint(const std::string& path, const StateDict& state);
// Reads a checkpoint file and verifies its checksums; errors name the file. A tensor holding a
// NaN or an infinity is refused too, naming it: no run or evaluation starts from such weights.
Result<StateDict> read_checkpoint(const std::string& path);
// The same on a checkpoint file's bytes; `path` only names it in errors.
Result<StateDict> parse_checkpoint(const std::string& bytes, const std::string& path);
// "" when every element of `t` (f32; other dtypes always pass) is finite, else the first
// offending value and its flat index, e.g. "nan at element 17".
std::string describe_non_finite(const Tensor& t);
// The index of the first NaN or infinity among x[0..n), or n when there is none.
size_t first_non_finite(const float* x, size_t n);
// Writes `bytes` to `path` atomically (temp + fsync + rename + directory fsync).
Status write_file_atomic(const std::string& path, const std::string& bytes);
// The same for the concatenation of `pieces`, written one after the other.
Status write_file_atomic(const std::string& path, std::span<const std::string_view> pieces);

}  // namespace mf::train
