// Reading untrusted JSON text (pipeline files, --set values, golden cases): nlohmann-json's
// parser with the limits a reader of any file needs, so that no input aborts or overflows the
// stack. A number outside the range of a double (1e309) is a parse error, not an exception that
// escapes; nesting deeper than kMaxJsonDepth is refused while parsing, before any recursive walk
// of the value (dump, copy, merge, validation) can run out of stack.
#pragma once

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "base/status.h"

namespace mf {

// The deepest nesting of arrays and objects accepted. Real files nest fewer than ten levels; a
// value this deep is still far from exhausting the stack of a recursive walk.
inline constexpr int kMaxJsonDepth = 256;

// Thrown by check_json_depth (from inside a parser callback, the one way to stop nlohmann's
// parser early).
class JsonDepthError : public std::runtime_error {
 public:
  JsonDepthError();
};

// For a parser callback: throws JsonDepthError when `event` opens an array or object with
// `depth` (the callback's first argument: the number of enclosing containers) of
// kMaxJsonDepth or more.
void check_json_depth(int depth, nlohmann::json::parse_event_t event);

// The message of a nlohmann-json exception without its "[json.exception.<kind>.<id>] " prefix;
// for a number out of range (out_of_range.406) it says what the limit is.
std::string json_error_text(const nlohmann::json::exception& e);

// Parses `text`: malformed text, an out-of-range number and too deep nesting are errors (the
// message says which and, for malformed text, where).
Result<nlohmann::json> parse_json(const std::string& text);

}  // namespace mf
