#include "graph/validate/context.h"

#include <algorithm>

#include "graph/json_util.h"

namespace mf::validate {

void Context::add(std::string pointer, std::string message, std::string expected, std::string found,
                  std::string node, std::string port, std::string param) {
  Diagnostic d = Diagnostic::at(file, std::move(pointer), std::move(message), std::move(expected),
                                std::move(found));
  d.node = std::move(node);
  d.port = std::move(port);
  d.param = std::move(param);
  out->push_back(std::move(d));
}

namespace {
std::string kind_word(const json& v) {
  if (v.is_number_integer()) return "int";
  if (v.is_number()) return "float";
  return v.type_name();
}

}  // namespace

std::string found_value(const json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return kind_word(v) + " " + s;
}

void check_keys(Context& cx, const json& obj, const std::string& ptr,
                const std::vector<std::string>& allowed, const std::string& node) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (std::find(allowed.begin(), allowed.end(), it.key()) != allowed.end()) continue;
    cx.add(pointer_join(ptr, it.key()), "unknown key '" + it.key() + "'",
           "one of " + join_names(nearest_names(it.key(), allowed, 3)), "'" + it.key() + "'", node);
  }
}

json resolve_params(Context& cx, const json* given, const std::vector<ParamSpec>& specs,
                    const std::string& ptr, const std::string& node, const std::string& owner) {
  json out = json::object();
  std::vector<std::string> names;
  for (const auto& s : specs) names.push_back(s.name);
  if (given != nullptr && !given->is_object()) {
    cx.add(ptr, "parameters must be an object", "object", found_value(*given), node);
    given = nullptr;
  }
  if (given != nullptr) {
    for (auto it = given->begin(); it != given->end(); ++it) {
      if (std::find(names.begin(), names.end(), it.key()) == names.end()) {
        cx.add(pointer_join(ptr, it.key()), "unknown parameter '" + it.key() + "' of " + owner,
               names.empty() ? "no parameters"
                             : "one of " + join_names(nearest_names(it.key(), names, 3)),
               "'" + it.key() + "'", node, "", it.key());
      }
    }
  }
  for (const auto& s : specs) {
    const json* v = nullptr;
    if (given != nullptr) {
      auto it = given->find(s.name);
      if (it != given->end()) v = &*it;
    }
    if (v == nullptr) {
      if (s.default_value) {
        out[s.name] = *s.default_value;
      } else {
        cx.add(ptr, "missing required parameter '" + s.name + "' of " + owner, describe_param(s),
               "nothing", node, "", s.name);
      }
      continue;
    }
    std::string m = check_param_value(s, *v);
    if (!m.empty()) {
      bool range = m.rfind("expected " + describe_param(s), 0) == 0 && (s.min || s.max) &&
                   (v->is_number() || v->is_array());
      cx.add(pointer_join(ptr, s.name),
             std::string(range ? "value out of range" : "bad value") + " for parameter '" + s.name +
                 "'",
             describe_param(s), found_value(*v), node, "", s.name);
    }
    out[s.name] = *v;
  }
  return out;
}

const json* get(const json& obj, const char* key) {
  if (!obj.is_object()) return nullptr;
  auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

std::optional<int64_t> resolve_ref(const json& root, const std::string& ref) {
  auto walk = [&](const std::vector<std::string>& parts) -> const json* {
    const json* cur = &root;
    for (const auto& p : parts) {
      if (cur->is_object()) {
        auto it = cur->find(p);
        if (it == cur->end()) return nullptr;
        cur = &*it;
      } else if (auto i = index_value(p); cur->is_array() && i && *i < cur->size()) {
        cur = &(*cur)[*i];
      } else {
        return nullptr;
      }
    }
    return cur;
  };
  auto parts = split_dots(ref);
  const json* v = walk(parts);
  if (v == nullptr && parts.size() == 2) v = walk({"resources", parts[0], "params", parts[1]});
  if (v == nullptr || !v->is_number_integer()) return std::nullopt;
  return v->get<int64_t>();
}

}  // namespace mf::validate
