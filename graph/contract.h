// Operator and resource contracts as data: typed named ports with symbolic shapes, parameters
// with defaults and ranges, declared resource uses, shardability, and a shape binder that binds
// a node's shape symbols from its parameters and the parameters of the resources it uses.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/status.h"
#include "graph/value.h"

namespace mf {

// A port: name, type key ("tensor.f32", "tensor.i32", "scalar.f64", "metrics") and symbolic
// shape. Each dim is an integer literal ("3"), a symbol ("E", "N"), a product ("6*N", "2*N*N")
// or "?" (any). An empty shape on a tensor port means "any rank, not checked".
struct PortSpec {
  std::string name;
  std::string type_key;
  std::vector<std::string> shape;
  std::string doc;
  bool optional = false;  // inputs only: may stay unconnected (the operator sees has_input false)
  // The position the operator's port handle (In / Out in contract_builder.h) reads; -1 when the
  // port was not built from a handle. Registration refuses a port standing elsewhere.
  int declared_index = -1;
};

enum class ParamKind : uint8_t { kInt, kFloat, kBool, kString, kJson, kIntArray, kFloatArray };
std::string_view param_kind_name(ParamKind kind);  // "int", "float", ...

struct ParamSpec {
  std::string name;
  ParamKind kind = ParamKind::kFloat;
  std::optional<nlohmann::json> default_value;  // absent = required
  std::optional<double> min;                    // inclusive; numbers and array elements
  std::optional<double> max;                    // inclusive
  std::vector<nlohmann::json> choices;          // empty = any
  std::string doc;
};

enum class Access : uint8_t { kRead, kWrite };
std::string_view access_name(Access a);  // "read" / "write"

// A resource slot the operator touches; the pipeline binds the slot to a named resource.
struct ResourceUse {
  std::string slot;
  std::string type_key;  // resource type, e.g. "env.simple_spread"; "*" accepts any type
  Access access = Access::kRead;
  std::string doc;
};

// Symbol -> value for one node.
class SymbolTable {
 public:
  // Binds `name`; an error if it is already bound to a different value.
  Status bind(std::string_view name, int64_t value);
  std::optional<int64_t> find(std::string_view name) const;
  bool contains(std::string_view name) const { return find(name).has_value(); }
  const std::vector<std::pair<std::string, int64_t>>& entries() const { return entries_; }
  void clear() { entries_.clear(); }

 private:
  std::vector<std::pair<std::string, int64_t>> entries_;
};

// Evaluates one symbolic dim; nullopt when a symbol is unbound, the dim is "?" or the product
// does not fit in int64 (then *overflow, when given, is set: a size, not an unknown).
std::optional<int64_t> eval_dim(std::string_view dim, const SymbolTable& symbols,
                                bool* overflow = nullptr);
// Whether the dim text is well formed (literal, symbol, product, "?").
bool dim_is_well_formed(std::string_view dim);
// Symbols mentioned by a dim ("6*N*N" -> {"N"}).
std::vector<std::string> dim_symbols(std::string_view dim);

// What a shape binder sees: the node's resolved parameters (defaults filled in) and, per
// declared resource slot, the resolved parameters of the bound resource.
struct BindContext {
  const nlohmann::json* params = nullptr;
  std::vector<std::pair<std::string, const nlohmann::json*>> resource_params;  // slot -> params
  const nlohmann::json* resource(std::string_view slot) const;  // nullptr when unbound
};
using ShapeBinder = std::function<Status(const BindContext&, SymbolTable&)>;

// Binder helpers. Binds each symbol to the integer parameter of the node.
ShapeBinder bind_from_params(std::vector<std::pair<std::string, std::string>> symbol_to_param);
// Binds each symbol to an integer parameter of the resource in `slot`.
ShapeBinder bind_from_resource(std::string slot,
                               std::vector<std::pair<std::string, std::string>> symbol_to_param);
// Runs every binder in order.
ShapeBinder bind_all(std::vector<ShapeBinder> binders);

struct OperatorContract {
  std::string name;  // "domain.snake_name"
  std::string doc;
  std::vector<PortSpec> inputs;
  std::vector<PortSpec> outputs;
  std::vector<ParamSpec> params;
  std::vector<ResourceUse> resources;
  // process() may be called on row blocks of dim 0 (the first tensor input, else the first
  // tensor output), each block writing only its rows.
  bool shardable = false;
  ShapeBinder bind;  // may be empty

  const PortSpec* find_input(std::string_view n) const;
  const PortSpec* find_output(std::string_view n) const;
  const ParamSpec* find_param(std::string_view n) const;
  const ResourceUse* find_resource(std::string_view slot) const;
  int input_index(std::string_view n) const;   // -1 when absent
  int output_index(std::string_view n) const;  // -1 when absent
};

// Checks `value` against `spec`; returns "" when fine, else a message like
// "expected int in [1, 64], found 0". `value` is never null-checked here: pass the present value.
std::string check_param_value(const ParamSpec& spec, const nlohmann::json& value);
// "int in [1, 64]", "one of [\"a\", \"b\"]" — the expectation in words.
std::string describe_param(const ParamSpec& spec);

// Contract self-check (names, duplicate ports, ports at their declared positions, well-formed
// dims, defaults valid); used by the registry so a broken contract is refused at registration.
Status check_contract(const OperatorContract& contract);

}  // namespace mf
