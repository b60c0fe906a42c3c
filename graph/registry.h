// The registry: operator contracts and factories, resource contracts and factories, looked up
// by name. Built-ins register through explicit register_<domain>_operators(Registry&) calls,
// plugins through their register function. Entries are shared so that a retired plugin's
// operators stay alive while a live graph still uses them.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "graph/contract.h"
#include "graph/operator.h"
#include "graph/resource.h"

namespace mf {

// Opaque tag of whoever registered an entry (a plugin handle). Registry never dereferences it
// beyond reading the name.
struct PluginOwner {
  std::string name;
};

struct OperatorEntry {
  OperatorContract contract;
  OperatorFactory factory;
  const PluginOwner* owner = nullptr;  // nullptr = built in
};

struct ResourceEntry {
  ResourceContract contract;
  ResourceFactory factory;
  const PluginOwner* owner = nullptr;
};

class Registry {
 public:
  Registry() = default;
  Registry(const Registry&) = delete;
  Registry& operator=(const Registry&) = delete;

  // The process-wide registry shared by the host and every plugin.
  static Registry& global();

  // Refuses a duplicate name or a malformed contract.
  Status add_operator(OperatorContract contract, OperatorFactory factory,
                      const PluginOwner* owner = nullptr);
  Status add_resource(ResourceContract contract, ResourceFactory factory,
                      const PluginOwner* owner = nullptr);
  // Op::contract() (built from Op's declarations) with a factory default-constructing Op.
  template <class Op>
  Status add_operator(const PluginOwner* owner = nullptr) {
    return add_operator(Op::contract(), operator_factory_of<Op>(), owner);
  }

  // Lookups. The raw pointer stays valid until the entry is retired and its last user drops it;
  // graphs hold the shared_ptr from acquire_*.
  const OperatorEntry* find_operator(std::string_view name) const;
  const ResourceEntry* find_resource(std::string_view type_key) const;
  std::shared_ptr<const OperatorEntry> acquire_operator(std::string_view name) const;
  std::shared_ptr<const ResourceEntry> acquire_resource(std::string_view type_key) const;

  // Up to k registered names closest to `name` (edit distance, then shared prefix).
  std::vector<std::string> nearest_operator_names(std::string_view name, int k = 3) const;
  std::vector<std::string> nearest_resource_names(std::string_view name, int k = 3) const;

  std::vector<std::string> operator_names() const;  // sorted
  std::vector<std::string> resource_names() const;  // sorted

  // Withdraws every entry registered by `owner` from lookup. Graphs built earlier keep their
  // shared entries alive until they are destroyed. Returns how many entries were withdrawn.
  int retire(const PluginOwner* owner);
  // How many built graphs (or other holders) still use an entry registered by `owner`, counting
  // entries already retired but not yet released.
  long live_uses(const PluginOwner* owner) const;

 private:
  mutable std::mutex mu_;
  std::map<std::string, std::shared_ptr<const OperatorEntry>, std::less<>> ops_;
  std::map<std::string, std::shared_ptr<const ResourceEntry>, std::less<>> resources_;
  std::vector<std::weak_ptr<const OperatorEntry>> retired_ops_;
  std::vector<std::weak_ptr<const ResourceEntry>> retired_resources_;
};

}  // namespace mf
