// Resources hold state across graph runs (environments, networks, buffers). Declared in the
// pipeline, created by a factory from the registry, referenced by name from nodes.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/state_dict.h"
#include "base/status.h"
#include "graph/contract.h"

namespace mf {

struct ResourceContext {
  std::string name;                        // the resource's name in the pipeline
  std::string type_key;                    // its type
  const nlohmann::json* params = nullptr;  // resolved, defaults filled in
  uint64_t seed = 0;                       // pipeline seed
  int threads = 1;                         // executor threads
  std::string pipeline_name;
  std::string pipeline_dir;                  // directory of the pipeline file ("" if none)
  const nlohmann::json* pipeline = nullptr;  // the whole resolved pipeline (read only)

  int64_t param_int(const std::string& key) const;         // 0 if absent
  double param_double(const std::string& key) const;       // 0 if absent
  bool param_bool(const std::string& key) const;           // false if absent
  std::string param_string(const std::string& key) const;  // "" if absent
};

class Resource {
 public:
  virtual ~Resource();
  // Called once after creation, before any graph is opened.
  virtual Status open(const ResourceContext& ctx);
  virtual Status close();
  virtual Status save_state(StateDict& out) const;
  virtual Status load_state(const StateDict& in);
};

struct ResourceContract {
  std::string type_key;  // "domain.snake_name"
  std::string doc;
  std::vector<ParamSpec> params;
};

using ResourceFactory = std::function<Result<std::unique_ptr<Resource>>(const ResourceContext&)>;

// A factory that default-constructs R (R::open receives the context).
template <class R>
ResourceFactory resource_factory_of() {
  return [](const ResourceContext&) -> Result<std::unique_ptr<Resource>> {
    return std::unique_ptr<Resource>(std::make_unique<R>());
  };
}

}  // namespace mf
