#include "tools/report/experiment.h"

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "tools/train/run_dir.h"

namespace mf::report {
namespace {

using nlohmann::ordered_json;

// A JSON integer >= 0 (written as 5 or built as 5: nlohmann keeps the two as unsigned / signed).
bool non_negative_integer(const ordered_json& v) {
  return v.is_number_unsigned() || (v.is_number_integer() && v.get<int64_t>() >= 0);
}

std::string type_name(const ordered_json& v) {
  return v.is_number_unsigned() || v.is_number_integer() ? "integer" : v.type_name();
}

struct Parser {
  std::string file;
  Diagnostics* problems;

  void problem(const std::string& pointer, const std::string& message,
               const std::string& expected = "", const std::string& found = "") {
    problems->push_back(Diagnostic::at(file, pointer, message, expected, found));
  }

  // Keys of object `j` at `pointer` outside `allowed` are errors (a typo never goes unnoticed).
  void check_keys(const ordered_json& j, const std::string& pointer,
                  const std::vector<std::string>& allowed) {
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    for (const auto& [key, value] : j.items()) {
      bool known = false;
      for (const auto& a : allowed) known = known || key == a;
      if (!known) problem(pointer + "/" + key, "unknown key '" + key + "'", "one of " + list);
    }
  }

  bool string_at(const ordered_json& j, const std::string& key, const std::string& pointer,
                 bool required, std::string* out) {
    if (!j.contains(key)) {
      if (required) problem(pointer, "missing key '" + key + "'", "a string");
      return false;
    }
    if (!j[key].is_string()) {
      problem(pointer + "/" + key, "'" + key + "' must be a string", "a string", type_name(j[key]));
      return false;
    }
    *out = j[key].get<std::string>();
    return true;
  }

  std::vector<uint64_t> seeds_at(const ordered_json& v, const std::string& pointer) {
    std::vector<uint64_t> seeds;
    if (!v.is_array() || v.empty()) {
      problem(pointer, "seeds must be a non-empty array of non-negative integers", "e.g. [1, 2, 3]",
              v.dump());
      return seeds;
    }
    std::set<uint64_t> seen;
    for (size_t i = 0; i < v.size(); ++i) {
      const std::string p = pointer + "/" + std::to_string(i);
      if (!non_negative_integer(v[i])) {
        problem(p, "a seed must be a non-negative integer", "a non-negative integer", v[i].dump());
        continue;
      }
      const uint64_t s = v[i].get<uint64_t>();
      if (!seen.insert(s).second) problem(p, "seed " + std::to_string(s) + " is listed twice");
      seeds.push_back(s);
    }
    return seeds;
  }
};

}  // namespace

Experiment parse_experiment(const ordered_json& j, const std::string& file, int seeds_override,
                            Diagnostics* problems) {
  Parser p{file, problems};
  Experiment ex;
  ex.file = file;
  if (!j.is_object()) {
    p.problem("", "an experiment must be a JSON object", "an object", type_name(j));
    return ex;
  }
  p.check_keys(
      j, "", {"format", "version", "name", "description", "seeds", "record", "runs", "references"});
  std::string format;
  if (p.string_at(j, "format", "", true, &format) && format != "marlflow-experiment")
    p.problem("/format", "not an experiment file", "\"marlflow-experiment\"", "\"" + format + "\"");
  if (!j.contains("version"))
    p.problem("", "missing key 'version'", "1");
  else if (j["version"] != 1)
    p.problem("/version", "unsupported experiment format version", "1", j["version"].dump());
  if (p.string_at(j, "name", "", true, &ex.name))
    if (std::string e = train::RunDirectory::check_tag(ex.name); !e.empty())
      p.problem("/name", "the name names the output folder: " + e, "", "\"" + ex.name + "\"");
  p.string_at(j, "description", "", false, &ex.description);
  if (j.contains("record")) {
    if (!non_negative_integer(j["record"]) || j["record"].get<uint64_t>() > 64)
      p.problem("/record", "record must be an integer in [0, 64]", "0..64", j["record"].dump());
    else
      ex.record = j["record"].get<int>();
  }
  std::vector<uint64_t> default_seeds;
  if (j.contains("seeds")) default_seeds = p.seeds_at(j["seeds"], "/seeds");
  if (seeds_override > 0) {
    default_seeds.clear();
    for (int s = 1; s <= seeds_override; ++s) default_seeds.push_back(static_cast<uint64_t>(s));
  }
  const std::filesystem::path base =
      file.empty() ? std::filesystem::path(".") : std::filesystem::path(file).parent_path();
  std::set<std::string> labels;
  for (const char* section : {"runs", "references"}) {
    const bool reference = std::string(section) == "references";
    if (!j.contains(section)) {
      if (!reference) p.problem("", "missing key 'runs'", "an array of runs");
      continue;
    }
    const ordered_json& list = j[section];
    const std::string sp = std::string("/") + section;
    if (!list.is_array() || (!reference && list.empty())) {
      p.problem(sp,
                std::string("'") + section + "' must be a" + (reference ? "n" : " non-empty") +
                    " array of objects",
                "[{\"label\": ..., \"pipeline\": ...}]", type_name(list));
      continue;
    }
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string ep = sp + "/" + std::to_string(i);
      const ordered_json& e = list[i];
      if (!e.is_object()) {
        p.problem(ep, "a run must be an object", "{\"label\": ..., \"pipeline\": ...}",
                  type_name(e));
        continue;
      }
      p.check_keys(e, ep, {"label", "pipeline", "set", "seeds"});
      ExperimentRun run;
      run.reference = reference;
      run.pointer = ep;
      if (p.string_at(e, "label", ep, true, &run.label)) {
        if (std::string err = train::RunDirectory::check_tag(run.label); !err.empty())
          p.problem(ep + "/label", "a label names result rows and run folders: " + err, "",
                    "\"" + run.label + "\"");
        else if (!labels.insert(run.label).second)
          p.problem(ep + "/label", "label '" + run.label + "' is used twice");
      }
      if (p.string_at(e, "pipeline", ep, true, &run.pipeline)) {
        const std::filesystem::path path = base / run.pipeline;
        std::error_code ec;
        if (!std::filesystem::is_regular_file(path, ec))
          p.problem(ep + "/pipeline", "no pipeline file '" + path.string() + "'",
                    "a pipeline JSON file (relative to the experiment file)");
        run.pipeline = path.lexically_normal().string();
      }
      if (e.contains("set")) {
        const ordered_json& sets = e["set"];
        if (!sets.is_array()) {
          p.problem(ep + "/set", "'set' must be an array of \"path=value\" strings",
                    "[\"resources.env.params.envs=10\"]", type_name(sets));
        } else {
          for (size_t k = 0; k < sets.size(); ++k) {
            const std::string s = sets[k].is_string() ? sets[k].get<std::string>() : "";
            if (!sets[k].is_string() || s.find('=') == std::string::npos || s.front() == '=') {
              p.problem(ep + "/set/" + std::to_string(k), "an override must be \"path=value\"",
                        "\"resources.env.params.envs=10\"", sets[k].dump());
              continue;
            }
            run.sets.push_back(s);
          }
        }
      }
      if (e.contains("seeds") && !(seeds_override > 0 && !reference))
        run.seeds = p.seeds_at(e["seeds"], ep + "/seeds");
      else if (!default_seeds.empty())
        run.seeds = default_seeds;
      else if (!e.contains("seeds"))
        p.problem(ep, "no seeds: give 'seeds' here or at the top level", "\"seeds\": [1, 2, 3]");
      ex.runs.push_back(std::move(run));
    }
  }
  return ex;
}

Experiment load_experiment(const std::string& file, int seeds_override, Diagnostics* problems) {
  std::ifstream f(file);
  if (!f) {
    problems->push_back(Diagnostic::at(file, "", "cannot read the experiment file"));
    return {};
  }
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str();
  ordered_json j;
  try {
    j = ordered_json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    Diagnostic d = Diagnostic::at(file, "", std::string("malformed JSON: ") + e.what());
    int line = 1, column = 1;
    for (size_t i = 0; i < e.byte && i < text.size(); ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    d.line = line;
    d.column = column;
    problems->push_back(d);
    return {};
  } catch (const std::exception& e) {
    problems->push_back(Diagnostic::at(file, "", std::string("malformed JSON: ") + e.what()));
    return {};
  }
  return parse_experiment(j, file, seeds_override, problems);
}

}  // namespace mf::report
