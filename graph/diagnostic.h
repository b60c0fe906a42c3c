// Diagnostics: one structured problem found while loading or validating a pipeline.
#pragma once

#include <string>
#include <vector>

namespace mf {

struct Diagnostic {
  std::string file;     // pipeline file ("<--set>" for a bad override, "" for in-memory JSON)
  std::string pointer;  // JSON pointer of the offending value, e.g. "/graphs/step/3/in/latent"
  std::string message;  // what is wrong
  std::string expected;
  std::string found;
  std::string node;   // node id, when the problem is in a node
  std::string port;   // port name, when about a port
  std::string param;  // parameter name, when about a parameter
  int line = 0;       // malformed JSON only (1-based)
  int column = 0;

  // "file:pointer: message (expected X, found Y)"
  std::string to_string() const;
  // A diagnostic about the value at `pointer` of `file`.
  static Diagnostic at(std::string file, std::string pointer, std::string message,
                       std::string expected = "", std::string found = "");
};

using Diagnostics = std::vector<Diagnostic>;

std::string format_diagnostics(const Diagnostics& ds);

}  // namespace mf
