// JSON helpers shared by pipeline loading and tools: pointers, nearest names.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace mf {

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
