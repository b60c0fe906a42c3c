// "extends": a pipeline file merged over its base files (docs/schema.md, section Extends).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "graph/diagnostic.h"

namespace mf {

// The marker of a node removed by a file that extends another: {"id": "x", "$remove": true}.
// Node fields never start with '$', so the marker cannot clash with one.
inline constexpr const char* kRemoveNodeKey = "$remove";

// Merges `derived` (read from `file`) over `base` (read from `base_file`) as "extends" does
// (docs/schema.md): objects deep-merge, arrays and scalars replace, except each graph's node list
// (graphs.<name>), which merges by node id: a known id overrides that node (an RFC 7386 merge
// patch: objects merge, null deletes a key), a new id with an "op" is appended after the base's
// nodes in the derived order, {"id", "$remove": true} removes a node. A node without "op" whose
// id the base lacks, a remove marker on an unknown id, a node without a string id and an id
// repeated in one list are reported (file, JSON pointer, the base's ids); false then.
bool merge_extends(nlohmann::json& base, const nlohmann::json& derived, const std::string& file,
                   const std::string& base_file, Diagnostics& out);
// Replaces `j` (read from `file` in directory `dir`) by its "extends" chain merged in order (the
// deepest base first); false when a problem (unreadable base, cycle, merge problem) was reported.
bool resolve_extends(nlohmann::json& j, const std::string& file, const std::string& dir,
                     Diagnostics& out);

}  // namespace mf
