#include "graph/registry.h"

#include <algorithm>
#include <exception>

#include "graph/json_util.h"

namespace mf {

Registry& Registry::global() {
  static Registry* r = new Registry();  // never destroyed: plugins may outlive static teardown
  return *r;
}

Status Registry::add_operator(OperatorContract contract, OperatorFactory factory,
                              const PluginOwner* owner) {
  MF_RETURN_IF_ERROR(check_contract(contract));
  if (!factory) return Status::error("operator '" + contract.name + "' has no factory");
  std::lock_guard<std::mutex> lock(mu_);
  if (ops_.count(contract.name)) {
    const auto& prev = ops_.find(contract.name)->second;
    return Status::error("operator '" + contract.name + "' is already registered" +
                         (prev->owner ? " by plugin '" + prev->owner->name + "'" : ""));
  }
  auto e = std::make_shared<OperatorEntry>();
  std::string name = contract.name;
  e->contract = std::move(contract);
  e->factory = std::move(factory);
  e->owner = owner;
  ops_.emplace(std::move(name), std::move(e));
  return Status();
}

Status Registry::add_resource(ResourceContract contract, ResourceFactory factory,
                              const PluginOwner* owner) {
  MF_RETURN_IF_ERROR(check_resource_contract(contract));
  if (!factory) return Status::error("resource '" + contract.type_key + "' has no factory");
  std::lock_guard<std::mutex> lock(mu_);
  if (resources_.count(contract.type_key))
    return Status::error("resource type '" + contract.type_key + "' is already registered");
  auto e = std::make_shared<ResourceEntry>();
  std::string key = contract.type_key;
  e->contract = std::move(contract);
  e->factory = std::move(factory);
  e->owner = owner;
  resources_.emplace(std::move(key), std::move(e));
  return Status();
}

const OperatorEntry* Registry::find_operator(std::string_view name) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = ops_.find(name);
  return it == ops_.end() ? nullptr : it->second.get();
}

const ResourceEntry* Registry::find_resource(std::string_view type_key) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = resources_.find(type_key);
  return it == resources_.end() ? nullptr : it->second.get();
}

std::shared_ptr<const OperatorEntry> Registry::acquire_operator(std::string_view name) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = ops_.find(name);
  return it == ops_.end() ? nullptr : it->second;
}

std::shared_ptr<const ResourceEntry> Registry::acquire_resource(std::string_view type_key) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = resources_.find(type_key);
  return it == resources_.end() ? nullptr : it->second;
}

namespace {
template <class Map>
std::vector<std::string> keys_of(const Map& m) {
  std::vector<std::string> out;
  for (const auto& [n, e] : m) out.push_back(n);
  return out;
}
}  // namespace

std::vector<std::string> Registry::nearest_operator_names(std::string_view name, int k) const {
  std::lock_guard<std::mutex> lock(mu_);
  return nearest_names(name, keys_of(ops_), k);
}

std::vector<std::string> Registry::nearest_resource_names(std::string_view name, int k) const {
  std::lock_guard<std::mutex> lock(mu_);
  return nearest_names(name, keys_of(resources_), k);
}

std::vector<std::string> Registry::operator_names() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<std::string> out;
  for (const auto& [n, e] : ops_) out.push_back(n);
  return out;
}

std::vector<std::string> Registry::resource_names() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<std::string> out;
  for (const auto& [n, e] : resources_) out.push_back(n);
  return out;
}

int Registry::retire(const PluginOwner* owner) {
  if (owner == nullptr) return 0;
  std::lock_guard<std::mutex> lock(mu_);
  int n = 0;
  for (auto it = ops_.begin(); it != ops_.end();) {
    if (it->second->owner == owner) {
      retired_ops_.push_back(it->second);
      it = ops_.erase(it);
      ++n;
    } else {
      ++it;
    }
  }
  for (auto it = resources_.begin(); it != resources_.end();) {
    if (it->second->owner == owner) {
      retired_resources_.push_back(it->second);
      it = resources_.erase(it);
      ++n;
    } else {
      ++it;
    }
  }
  return n;
}

long Registry::live_uses(const PluginOwner* owner) const {
  std::lock_guard<std::mutex> lock(mu_);
  long n = 0;
  for (const auto& [k, e] : ops_)
    if (e->owner == owner) n += e.use_count() - 1;
  for (const auto& [k, e] : resources_)
    if (e->owner == owner) n += e.use_count() - 1;
  for (const auto& w : retired_ops_)
    if (auto e = w.lock(); e && e->owner == owner) n += e.use_count() - 1;
  for (const auto& w : retired_resources_)
    if (auto e = w.lock(); e && e->owner == owner) n += e.use_count() - 1;
  return n;
}

}  // namespace mf
