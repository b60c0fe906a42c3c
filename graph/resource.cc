#include "graph/resource.h"

#include <cctype>
#include <limits>
#include <set>
#include <stdexcept>

namespace mf {

Resource::~Resource() = default;
Status Resource::open(const ResourceContext&) {
  return Status();
}
Status Resource::close() {
  return Status();
}
Status Resource::save_state(StateDict&) const {
  return Status();
}
Status Resource::load_state(const StateDict&) {
  return Status();
}
const void* Resource::find_interface(std::string_view) const {
  return nullptr;
}

std::string describe_capability(std::string_view id) {
  // The framework's own interfaces (graph/env_shape.h, graph/report.h); a plugin's id is quoted.
  if (id == "mf.env_shape")
    return "an environment (agents, observation layout, action space) ('mf.env_shape')";
  if (id == "mf.counter_source")
    return "work counters (env, agent and gradient steps) ('mf.counter_source')";
  if (id == "mf.episode_reporter") return "finished-episode rows ('mf.episode_reporter')";
  return "the capability '" + std::string(id) + "'";
}

const BoundDependency* ResourceContext::find_dependency(std::string_view param) const {
  for (const auto& d : dependencies)
    if (d.param == param) return &d;
  return nullptr;
}

int64_t saturating_product(std::initializer_list<int64_t> factors) {
  int64_t p = 1;
  for (int64_t f : factors)
    if (__builtin_mul_overflow(p, f, &p)) return std::numeric_limits<int64_t>::max();
  return p;
}

int64_t saturating_sum(int64_t a, int64_t b) {
  int64_t s = 0;
  return __builtin_add_overflow(a, b, &s) ? std::numeric_limits<int64_t>::max() : s;
}

const ParamSpec* ResourceContract::find_param(std::string_view n) const {
  for (const auto& p : params)
    if (p.name == n) return &p;
  return nullptr;
}

const ResourceDependency* ResourceContract::find_dependency(std::string_view param) const {
  for (const auto& d : dependencies)
    if (d.param == param) return &d;
  return nullptr;
}

bool ResourceContract::provides_capability(std::string_view id) const {
  for (const auto& p : provides)
    if (p == id) return true;
  return false;
}

bool interface_id_is_well_formed(std::string_view id) {
  const size_t dot = id.find('.');
  if (dot == std::string_view::npos || dot == 0 || dot + 1 == id.size()) return false;
  for (char c : id)
    if (!(std::islower(static_cast<unsigned char>(c)) ||
          std::isdigit(static_cast<unsigned char>(c)) || c == '_' || c == '.'))
      return false;
  return true;
}

Status check_resource_contract(const ResourceContract& c) {
  if (c.type_key.empty() || c.type_key.find('.') == std::string::npos)
    return Status::error("resource type '" + c.type_key + "' must be domain.snake_name");
  std::set<std::string> seen;
  for (const auto& p : c.params) {
    if (!seen.insert(p.name).second)
      return Status::error(c.type_key + ": duplicate parameter '" + p.name + "'");
    if (p.default_value) {
      std::string m = check_param_value(p, *p.default_value);
      if (!m.empty())
        return Status::error(c.type_key + ": default of parameter '" + p.name + "': " + m);
    }
  }
  seen.clear();
  for (const auto& d : c.dependencies) {
    const std::string what = c.type_key + ": dependency through parameter '" + d.param + "'";
    if (d.param.empty()) return Status::error(c.type_key + ": a dependency names no parameter");
    const ParamSpec* p = c.find_param(d.param);
    if (p == nullptr)
      return Status::error(what + ": no such parameter (declare it as a string parameter)");
    if (p->kind != ParamKind::kString)
      return Status::error(what + ": the parameter is " + std::string(param_kind_name(p->kind)) +
                           ", expected string (it holds a resource name)");
    if (d.capability.empty()) return Status::error(what + ": empty capability id");
    if (!interface_id_is_well_formed(d.capability))
      return Status::error(what + ": capability id '" + d.capability +
                           "' must be domain.snake_name, e.g. mf.env_shape");
    if (!seen.insert(d.param).second)
      return Status::error(c.type_key + ": parameter '" + d.param +
                           "' is declared as a dependency twice");
  }
  seen.clear();
  for (const auto& id : c.provides) {
    if (!interface_id_is_well_formed(id))
      return Status::error(c.type_key + ": provided capability id '" + id +
                           "' must be domain.snake_name, e.g. mf.env_shape");
    if (!seen.insert(id).second)
      return Status::error(c.type_key + ": capability '" + id + "' is provided twice");
  }
  return Status();
}

namespace {
// The resolved parameter `k`. Every declared parameter is present (defaults filled in), so a
// missing one is a name the contract lacks: refused, as OpenContext's by-name lookups are, by
// failing the resource's open (the runtime and the plugin swap turn the exception into an error
// naming the resource).
const nlohmann::json* at(const nlohmann::json* p, const std::string& k) {
  const bool object = p != nullptr && p->is_object();
  if (object) {
    auto it = p->find(k);
    if (it != p->end()) return &*it;
  }
  std::string names;
  if (object)
    for (auto it = p->begin(); it != p->end(); ++it)
      names += (names.empty() ? "'" : ", '") + it.key() + "'";
  throw std::invalid_argument("parameter '" + k + "' is not in the contract; parameters: " +
                              (names.empty() ? "none" : names));
}
}  // namespace

int64_t ResourceContext::param_int(const std::string& key) const {
  const auto* v = at(params, key);
  // Validation admits only integers for an int parameter; a float (which get<int64_t> would
  // convert with undefined behaviour out of range) is never one.
  return v && v->is_number_integer() ? v->get<int64_t>() : 0;
}
double ResourceContext::param_double(const std::string& key) const {
  const auto* v = at(params, key);
  return v && v->is_number() ? v->get<double>() : 0.0;
}
bool ResourceContext::param_bool(const std::string& key) const {
  const auto* v = at(params, key);
  return v && v->is_boolean() ? v->get<bool>() : false;
}
std::string ResourceContext::param_string(const std::string& key) const {
  const auto* v = at(params, key);
  return v && v->is_string() ? v->get<std::string>() : std::string();
}

}  // namespace mf
