#include "graph/json_util.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

namespace mf {

std::string read_regular_file(const std::string& path, size_t max_bytes, std::string* text) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) return "cannot be read (no such file)";
  if (fs::is_directory(st)) return "is a directory";
  if (!fs::is_regular_file(st)) {
    const char* kind = fs::is_fifo(st)             ? "a FIFO"
                       : fs::is_character_file(st) ? "a character device"
                       : fs::is_block_file(st)     ? "a block device"
                       : fs::is_socket(st)         ? "a socket"
                                                   : "not a file";
    return std::string("is not a regular file (") + kind + ")";
  }
  std::ifstream f(path, std::ios::binary);
  if (!f) return "cannot be read";
  // Read in chunks up to one byte past the bound, not by the size stat reports: that may be
  // wrong (/proc) or change while reading.
  std::string buf;
  char chunk[65536];
  while (f && buf.size() <= max_bytes) {
    f.read(chunk, sizeof chunk);
    buf.append(chunk, static_cast<size_t>(f.gcount()));
  }
  if (f.bad()) return "cannot be read";
  if (buf.size() > max_bytes) return "has more than " + std::to_string(max_bytes) + " bytes";
  *text = std::move(buf);
  return "";
}

std::string pointer_token(std::string_view token) {
  std::string out;
  for (char c : token) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

std::string pointer_join(const std::string& base, std::string_view token) {
  return base + "/" + pointer_token(token);
}

std::string pointer_join(const std::string& base, size_t index) {
  return base + "/" + std::to_string(index);
}

namespace {
size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}
}  // namespace

std::vector<std::string> nearest_names(std::string_view name,
                                       const std::vector<std::string>& candidates, int k) {
  // Ranked by edit distance, then by how much of the candidate lies past the shared prefix.
  std::vector<std::pair<std::pair<size_t, size_t>, std::string>> scored;
  for (const auto& c : candidates) {
    size_t common = 0;
    while (common < c.size() && common < name.size() && c[common] == name[common]) ++common;
    scored.push_back({{edit_distance(name, c), c.size() - common}, c});
  }
  std::stable_sort(scored.begin(), scored.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<std::string> out;
  for (const auto& s : scored) {
    if (static_cast<int>(out.size()) >= k) break;
    out.push_back(s.second);
  }
  return out;
}

std::string join_names(const std::vector<std::string>& names, std::string_view sep) {
  std::string s;
  for (size_t i = 0; i < names.size(); ++i) {
    if (i) s += sep;
    s += names[i];
  }
  return s;
}

}  // namespace mf
