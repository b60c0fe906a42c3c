#include "graph/resource.h"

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

namespace {
const nlohmann::json* at(const nlohmann::json* p, const std::string& k) {
  if (p == nullptr || !p->is_object()) return nullptr;
  auto it = p->find(k);
  return it == p->end() ? nullptr : &*it;
}
}  // namespace

int64_t ResourceContext::param_int(const std::string& key) const {
  const auto* v = at(params, key);
  return v && v->is_number() ? v->get<int64_t>() : 0;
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
