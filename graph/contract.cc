#include "graph/contract.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <set>

namespace mf {

std::string_view param_kind_name(ParamKind kind) {
  switch (kind) {
    case ParamKind::kInt:
      return "int";
    case ParamKind::kFloat:
      return "float";
    case ParamKind::kBool:
      return "bool";
    case ParamKind::kString:
      return "string";
    case ParamKind::kJson:
      return "json";
    case ParamKind::kIntArray:
      return "int_array";
    case ParamKind::kFloatArray:
      return "float_array";
  }
  return "?";
}

std::string_view access_name(Access a) {
  return a == Access::kRead ? "read" : "write";
}

Status SymbolTable::bind(std::string_view name, int64_t value) {
  for (auto& [k, v] : entries_) {
    if (k == name) {
      if (v == value) return Status();
      return Status::error("symbol " + std::string(name) + " bound to " + std::to_string(v) +
                           " and to " + std::to_string(value));
    }
  }
  entries_.emplace_back(std::string(name), value);
  return Status();
}

std::optional<int64_t> SymbolTable::find(std::string_view name) const {
  for (const auto& [k, v] : entries_)
    if (k == name) return v;
  return std::nullopt;
}

namespace {

// Splits "6*N*N" into factors; empty vector if malformed.
std::vector<std::string_view> factors(std::string_view dim) {
  std::vector<std::string_view> out;
  size_t start = 0;
  while (start <= dim.size()) {
    size_t star = dim.find('*', start);
    std::string_view f =
        dim.substr(start, star == std::string_view::npos ? dim.size() - start : star - start);
    if (f.empty()) return {};
    out.push_back(f);
    if (star == std::string_view::npos) break;
    start = star + 1;
  }
  return out;
}

bool is_literal(std::string_view f) {
  if (f.empty()) return false;
  for (char c : f)
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  return true;
}

bool is_symbol(std::string_view f) {
  if (f.empty() || !(std::isalpha(static_cast<unsigned char>(f[0])) || f[0] == '_')) return false;
  for (char c : f)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  return true;
}

}  // namespace

bool dim_is_well_formed(std::string_view dim) {
  if (dim == "?") return true;
  auto fs = factors(dim);
  if (fs.empty()) return false;
  for (auto f : fs)
    if (!is_literal(f) && !is_symbol(f)) return false;
  return true;
}

std::vector<std::string> dim_symbols(std::string_view dim) {
  std::vector<std::string> out;
  if (dim == "?") return out;
  for (auto f : factors(dim))
    if (is_symbol(f)) out.emplace_back(f);
  return out;
}

std::optional<int64_t> eval_dim(std::string_view dim, const SymbolTable& symbols, bool* overflow) {
  if (overflow != nullptr) *overflow = false;
  if (dim == "?") return std::nullopt;
  auto fs = factors(dim);
  if (fs.empty()) return std::nullopt;
  int64_t v = 1;
  bool wrapped = false;
  for (auto f : fs) {
    int64_t x = 0;
    if (is_literal(f)) {
      // from_chars, not stoll: a literal beyond int64 is an overflow, not an exception.
      auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), x);
      wrapped = wrapped || ec != std::errc() || end != f.data() + f.size();
    } else {
      auto s = symbols.find(f);
      if (!s) return std::nullopt;
      x = *s;
    }
    wrapped = wrapped || __builtin_mul_overflow(v, x, &v);
  }
  if (wrapped) {
    if (overflow != nullptr) *overflow = true;
    return std::nullopt;
  }
  return v;
}

const nlohmann::json* BindContext::resource(std::string_view slot) const {
  for (const auto& [s, p] : resource_params)
    if (s == slot) return p;
  return nullptr;
}

namespace {
Status bind_ints(const nlohmann::json* obj, const std::string& where,
                 const std::vector<std::pair<std::string, std::string>>& map, SymbolTable& st) {
  if (obj == nullptr) return Status::error(where + " is not bound");
  for (const auto& [sym, key] : map) {
    auto it = obj->find(key);
    if (it == obj->end() || !it->is_number_integer())
      return Status::error(where + " has no integer parameter '" + key + "' for symbol " + sym);
    MF_RETURN_IF_ERROR(st.bind(sym, it->get<int64_t>()));
  }
  return Status();
}
}  // namespace

ShapeBinder bind_from_params(std::vector<std::pair<std::string, std::string>> symbol_to_param) {
  return [map = std::move(symbol_to_param)](const BindContext& ctx, SymbolTable& st) {
    return bind_ints(ctx.params, "node", map, st);
  };
}

ShapeBinder bind_from_resource(std::string slot,
                               std::vector<std::pair<std::string, std::string>> symbol_to_param) {
  return [slot = std::move(slot), map = std::move(symbol_to_param)](const BindContext& ctx,
                                                                    SymbolTable& st) {
    return bind_ints(ctx.resource(slot), "resource slot '" + slot + "'", map, st);
  };
}

ShapeBinder bind_all(std::vector<ShapeBinder> binders) {
  return [bs = std::move(binders)](const BindContext& ctx, SymbolTable& st) {
    for (const auto& b : bs)
      if (b) MF_RETURN_IF_ERROR(b(ctx, st));
    return Status();
  };
}

const PortSpec* OperatorContract::find_input(std::string_view n) const {
  for (const auto& p : inputs)
    if (p.name == n) return &p;
  return nullptr;
}
const PortSpec* OperatorContract::find_output(std::string_view n) const {
  for (const auto& p : outputs)
    if (p.name == n) return &p;
  return nullptr;
}
const ParamSpec* OperatorContract::find_param(std::string_view n) const {
  for (const auto& p : params)
    if (p.name == n) return &p;
  return nullptr;
}
const ResourceUse* OperatorContract::find_resource(std::string_view slot) const {
  for (const auto& r : resources)
    if (r.slot == slot) return &r;
  return nullptr;
}
int OperatorContract::input_index(std::string_view n) const {
  for (size_t i = 0; i < inputs.size(); ++i)
    if (inputs[i].name == n) return static_cast<int>(i);
  return -1;
}
int OperatorContract::output_index(std::string_view n) const {
  for (size_t i = 0; i < outputs.size(); ++i)
    if (outputs[i].name == n) return static_cast<int>(i);
  return -1;
}

namespace {
std::string num_str(double v) {
  if (std::floor(v) == v && std::fabs(v) < 1e15) return std::to_string(static_cast<int64_t>(v));
  nlohmann::json j = v;
  return j.dump();
}

std::string kind_of_json(const nlohmann::json& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return "bool";
  if (v.is_number_integer()) return "int";
  if (v.is_number()) return "float";
  if (v.is_string()) return "string";
  if (v.is_array()) return "array";
  return "object";
}

std::string check_number(const ParamSpec& s, double v) {
  if ((s.min && v < *s.min) || (s.max && v > *s.max)) return "out of range";
  return "";
}
}  // namespace

std::string describe_param(const ParamSpec& s) {
  std::string d(param_kind_name(s.kind));
  if (s.min || s.max) {
    d += " in [" + (s.min ? num_str(*s.min) : std::string("-inf")) + ", " +
         (s.max ? num_str(*s.max) : std::string("inf")) + "]";
  }
  if (!s.choices.empty()) d += " one of " + nlohmann::json(s.choices).dump();
  return d;
}

std::string check_param_value(const ParamSpec& s, const nlohmann::json& v) {
  auto bad = [&]() { return "expected " + describe_param(s) + ", found " + v.dump(); };
  switch (s.kind) {
    case ParamKind::kInt:
      if (!v.is_number_integer()) return "expected int, found " + kind_of_json(v) + " " + v.dump();
      if (!check_number(s, static_cast<double>(v.get<int64_t>())).empty()) return bad();
      break;
    case ParamKind::kFloat:
      if (!v.is_number()) return "expected float, found " + kind_of_json(v) + " " + v.dump();
      if (!check_number(s, v.get<double>()).empty()) return bad();
      break;
    case ParamKind::kBool:
      if (!v.is_boolean()) return "expected bool, found " + kind_of_json(v) + " " + v.dump();
      break;
    case ParamKind::kString:
      if (!v.is_string()) return "expected string, found " + kind_of_json(v) + " " + v.dump();
      break;
    case ParamKind::kJson:
      break;
    case ParamKind::kIntArray:
    case ParamKind::kFloatArray: {
      const bool ints = s.kind == ParamKind::kIntArray;
      if (!v.is_array()) return "expected " + describe_param(s) + ", found " + kind_of_json(v);
      for (const auto& e : v) {
        if (ints ? !e.is_number_integer() : !e.is_number()) return bad();
        if (!check_number(s, e.get<double>()).empty()) return bad();
      }
      break;
    }
  }
  if (!s.choices.empty()) {
    bool found = false;
    for (const auto& c : s.choices) found = found || c == v;
    if (!found) return bad();
  }
  return "";
}

Status check_contract(const OperatorContract& c) {
  if (c.name.empty() || c.name.find('.') == std::string::npos)
    return Status::error("operator name '" + c.name + "' must be domain.snake_name");
  std::set<std::string> seen;
  auto check_ports = [&](const std::vector<PortSpec>& ports, const char* what) -> Status {
    seen.clear();
    for (size_t i = 0; i < ports.size(); ++i) {
      const PortSpec& p = ports[i];
      if (!seen.insert(p.name).second)
        return Status::error(c.name + ": duplicate " + what + " port '" + p.name + "'");
      if (p.declared_index >= 0 && static_cast<size_t>(p.declared_index) != i)
        return Status::error(c.name + ": " + what + " port '" + p.name + "' is declared at index " +
                             std::to_string(p.declared_index) + " but stands at position " +
                             std::to_string(i) + " of the " + what + "s");
      if (value_kind_of(p.type_key) == ValueKind::kNone)
        return Status::error(c.name + ": port '" + p.name + "' has unknown type '" + p.type_key +
                             "'");
      for (const auto& d : p.shape)
        if (!dim_is_well_formed(d))
          return Status::error(c.name + ": port '" + p.name + "' has malformed dim '" + d + "'");
    }
    return Status();
  };
  MF_RETURN_IF_ERROR(check_ports(c.inputs, "input"));
  MF_RETURN_IF_ERROR(check_ports(c.outputs, "output"));
  seen.clear();
  for (const auto& p : c.params) {
    if (!seen.insert(p.name).second)
      return Status::error(c.name + ": duplicate parameter '" + p.name + "'");
    if (p.default_value && p.default_value->is_discarded())
      return Status::error(c.name + ": default of parameter '" + p.name + "' is not valid JSON");
    if (p.default_value) {
      std::string m = check_param_value(p, *p.default_value);
      if (!m.empty())
        return Status::error(c.name + ": default of parameter '" + p.name + "': " + m);
    }
  }
  seen.clear();
  for (const auto& r : c.resources)
    if (!seen.insert(r.slot).second)
      return Status::error(c.name + ": duplicate resource slot '" + r.slot + "'");
  return Status();
}

}  // namespace mf
