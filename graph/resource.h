// Resources hold state across graph runs (environments, networks, buffers). Declared in the
// pipeline, created by a factory from the registry, referenced by name from nodes.
//
// A resource may depend on other resources (a policy on the env whose shape it takes): its
// contract names the string parameter that holds the other resource's name and the capability
// (an interface id such as "mf.env_shape") that resource must provide. Validation checks every
// dependency, the runtime opens dependencies first, and open() reaches them through
// ResourceContext::dependency<T>(param). Capabilities are looked up by interface id
// (Resource::find_interface / interface_cast), never by dynamic_cast, whose success across two
// shared libraries depends on how they were linked.
#pragma once

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "base/state_dict.h"
#include "base/status.h"
#include "graph/collective.h"
#include "graph/contract.h"
#include "graph/env_shape.h"

namespace mf {

class Resource;

// One declared dependency of a resource as bound by the runtime: the parameter, the resource it
// names, and that resource's live instance (already opened).
struct BoundDependency {
  std::string param;       // e.g. "env"
  std::string capability;  // interface id the dependency provides, e.g. "mf.env_shape"
  std::string resource;    // the named resource, e.g. "env"
  const Resource* instance = nullptr;
};

// The capability behind an interface id in words ("an environment (agents, observation layout,
// action space)") for messages; ids the framework does not know are quoted.
std::string describe_capability(std::string_view id);

struct ResourceContext {
  std::string name;                        // the resource's name in the pipeline
  std::string type_key;                    // its type
  const nlohmann::json* params = nullptr;  // resolved, defaults filled in
  uint64_t seed = 0;                       // pipeline seed
  int threads = 1;                         // executor threads
  // The ranks of the data-parallel job this process is one of; null in a single process.
  Collective* collective = nullptr;
  std::string pipeline_name;
  std::string pipeline_dir;                  // directory of the pipeline file ("" if none)
  const nlohmann::json* pipeline = nullptr;  // the whole resolved pipeline (read only)
  // Every declared dependency, opened before this resource. The instances are valid during
  // open(); copy what you need (a later hot swap may replace a dependency).
  std::vector<BoundDependency> dependencies;

  // Parameters by name (0 / false / "" for a value of another JSON type). A name the contract
  // does not declare throws std::invalid_argument naming it and the declared ones, which fails
  // the resource's open with that message (as OpenContext's by-name lookups fail open).
  int64_t param_int(const std::string& key) const;
  double param_double(const std::string& key) const;
  bool param_bool(const std::string& key) const;
  std::string param_string(const std::string& key) const;

  // The dependency declared through parameter `param`, or nullptr.
  const BoundDependency* find_dependency(std::string_view param) const;
  // The interface T (by T::kInterfaceId) of the dependency named by parameter `param`, or an
  // error naming this resource, the parameter, the named resource and the capability.
  template <class T>
  Result<const T*> dependency(std::string_view param) const;
};

class Resource {
 public:
  virtual ~Resource();
  // Called once after creation, before any graph is opened; declared dependencies are open.
  virtual Status open(const ResourceContext& ctx);
  virtual Status close();
  virtual Status save_state(StateDict& out) const;
  virtual Status load_state(const StateDict& in);
  // The object implementing interface `id` (an object of the type whose kInterfaceId is `id`,
  // living as long as this resource), or nullptr. Default: no interfaces. Override it for every
  // capability the contract declares in `provides` (the runtime checks this after open).
  virtual const void* find_interface(std::string_view id) const;
};

// The interface T of `r` (T::kInterfaceId), or nullptr when r is null or does not provide it.
template <class T>
const T* interface_cast(const Resource* r) {
  return r == nullptr ? nullptr : static_cast<const T*>(r->find_interface(T::kInterfaceId));
}
// Mutable access for the owner of a non-const resource (e.g. clearing an EpisodeReporter):
// find_interface returns a pointer into `*r` itself, so dropping the const is sound.
template <class T>
T* interface_cast(Resource* r) {
  return const_cast<T*>(interface_cast<T>(static_cast<const Resource*>(r)));
}

template <class T>
Result<const T*> ResourceContext::dependency(std::string_view param) const {
  const BoundDependency* d = find_dependency(param);
  if (d == nullptr)
    return Status::error("resource '" + name + "' (" + type_key +
                         ") declares no dependency through parameter '" + std::string(param) + "'");
  const T* p = interface_cast<T>(d->instance);
  if (p == nullptr)
    return Status::error("resource '" + name + "': parameter '" + d->param + "' names '" +
                         d->resource + "', which does not provide " +
                         describe_capability(T::kInterfaceId) +
                         (d->instance == nullptr ? " (it is not open)" : ""));
  return p;
}

// A declared dependency: the string parameter holding the other resource's name, the
// capability (interface id) that resource must provide, and what it is used for.
struct ResourceDependency {
  std::string param;       // a declared kString parameter, e.g. "env"
  std::string capability;  // e.g. "mf.env_shape"
  std::string doc;
};

// What a resource's memory estimate sees (ResourceContract::memory): its resolved parameters and,
// when it depends on an env (a dependency on EnvShape::kInterfaceId) whose contract has
// `static_env_shape`, that env's shape.
struct ResourceSizing {
  const nlohmann::json* params = nullptr;
  const EnvShape* env =
      nullptr;  // nullptr: no env dependency, or its shape is not known statically
};

// One part of a resource's memory: bytes and what they are ("rollout buffer [T=75, E=8, N=3]").
struct MemoryPart {
  int64_t bytes = 0;
  std::string what;
  bool on_first_write = false;  // allocated when first written, not at open (a replay)
  // Of `bytes`, what save_state copies into a checkpoint's state (at most: a full replay's
  // contents; a network's parameters and optimiser moments, not its gradients).
  int64_t saved = 0;
};

// The product of non-negative factors, INT64_MAX when it overflows (for MemoryPart::bytes).
int64_t saturating_product(std::initializer_list<int64_t> factors);
// a + b of non-negative values, INT64_MAX when it overflows.
int64_t saturating_sum(int64_t a, int64_t b);

struct ResourceContract {
  std::string type_key;  // "domain.snake_name"
  std::string doc;
  std::vector<ParamSpec> params;
  std::vector<ResourceDependency> dependencies;
  std::vector<std::string> provides;  // interface ids find_interface answers
  // Optional, for validation's memory estimate (graph/validate/memory.cc): what the resource
  // will hold once open (env state, buffers), from its parameters alone, so that a pipeline too
  // large for the machine is refused before anything is allocated. Empty: not counted. Bytes
  // must not overflow: saturate at INT64_MAX.
  std::function<std::vector<MemoryPart>(const ResourceSizing&)> memory;
  // Optional, for an env resource (provides EnvShape::kInterfaceId): its EnvShape from its
  // resolved parameters, as find_interface would give it once open; an error when the
  // parameters do not make an env. Lets the resources built on it be sized by `memory`.
  std::function<Result<EnvShape>(const nlohmann::json& params)> static_env_shape;

  const ParamSpec* find_param(std::string_view n) const;
  const ResourceDependency* find_dependency(std::string_view param) const;
  bool provides_capability(std::string_view id) const;
};

// Whether `id` is a well-formed interface id: "domain.snake_name" (lower case, digits, '_').
bool interface_id_is_well_formed(std::string_view id);

// Contract self-check (type key, duplicate parameters, defaults valid, every dependency on a
// declared string parameter with a well-formed capability id, well-formed unique `provides`);
// used by the registry so a malformed declaration is refused at registration.
Status check_resource_contract(const ResourceContract& contract);

using ResourceFactory = std::function<Result<std::unique_ptr<Resource>>(const ResourceContext&)>;

// A factory that default-constructs R (R::open receives the context).
template <class R>
ResourceFactory resource_factory_of() {
  return [](const ResourceContext&) -> Result<std::unique_ptr<Resource>> {
    return std::unique_ptr<Resource>(std::make_unique<R>());
  };
}

}  // namespace mf
