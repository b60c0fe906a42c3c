#include "graph/diagnostic.h"

#include <sstream>
#include <utility>

namespace mf {

std::string Diagnostic::to_string() const {
  std::ostringstream s;
  s << (file.empty() ? std::string("<pipeline>") : file);
  if (line > 0) s << ':' << line << ':' << column;
  s << ':' << (pointer.empty() ? std::string("/") : pointer) << ": ";
  if (!node.empty()) s << "node '" << node << "': ";
  s << message;
  if (!expected.empty() || !found.empty()) {
    s << " (";
    if (!expected.empty()) s << "expected " << expected;
    if (!expected.empty() && !found.empty()) s << ", ";
    if (!found.empty()) s << "found " << found;
    s << ')';
  }
  return s.str();
}

std::string format_diagnostics(const Diagnostics& ds) {
  std::string s;
  for (const auto& d : ds) {
    s += d.to_string();
    s += '\n';
  }
  return s;
}

Diagnostic Diagnostic::at(std::string file, std::string pointer, std::string message,
                          std::string expected, std::string found) {
  Diagnostic d;
  d.file = std::move(file);
  d.pointer = std::move(pointer);
  d.message = std::move(message);
  d.expected = std::move(expected);
  d.found = std::move(found);
  return d;
}

}  // namespace mf
