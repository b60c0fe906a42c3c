// JSON helpers shared by pipeline loading and tools: pointers, nearest names.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace mf {

// The largest pipeline file read (pipelines are a few KiB): a bound on what a file can make the
// loader read and hold.
inline constexpr size_t kMaxPipelineFileBytes = size_t{16} << 20;

// Reads `path` into *text when it is a regular file (after symlinks) of at most `max_bytes`;
// else "" is not returned but the problem ("is a directory", "is not a regular file (a
// character device)", "has more than 16777216 bytes", "cannot be read"). A FIFO or a device is
// never opened: reading /dev/zero or a FIFO without a writer would not end.
std::string read_regular_file(const std::string& path, size_t max_bytes, std::string* text);

// Escapes one JSON-pointer token ("~" -> "~0", "/" -> "~1").
std::string pointer_token(std::string_view token);
// base + "/" + escaped token.
std::string pointer_join(const std::string& base, std::string_view token);
std::string pointer_join(const std::string& base, size_t index);

// Up to k candidates closest to `name` (edit distance), e.g. for "did you mean".
std::vector<std::string> nearest_names(std::string_view name,
                                       const std::vector<std::string>& candidates, int k = 3);
// "a, b, c"
std::string join_names(const std::vector<std::string>& names, std::string_view sep = ", ");

}  // namespace mf
