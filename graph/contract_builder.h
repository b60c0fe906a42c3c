// Declarations an operator makes beside its class, and the builders that turn them into its
// contract. A port handle carries the position the contract gives the port, so ctx.in(kObs)
// reads exactly the input the contract declares as "obs" (registration refuses a contract whose
// declared positions disagree with the list order). A parameter handle carries name, kind,
// default, range and doc, so ctx.param(kHorizon) reads the declared parameter with its C++ type
// (a declaration missing from the contract fails open()). Declarations are constexpr: they cost
// nothing per tick and sit next to the code that reads them.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "graph/contract.h"
#include "graph/value.h"

namespace mf {

// A list of fixed capacity usable in constant expressions (choices, array defaults). More than
// Capacity items in a constexpr declaration is a compile error.
template <class T, size_t Capacity>
struct FixedList {
  std::array<T, Capacity> items{};
  size_t size = 0;
  constexpr FixedList() = default;
  constexpr FixedList(std::initializer_list<T> values) {
    for (const T& v : values) {
      if (size == Capacity) throw std::length_error("FixedList: too many items");
      items[size++] = v;
    }
  }
  constexpr const T* begin() const { return items.data(); }
  constexpr const T* end() const { return items.data() + size; }
};

// ---- ports ----------------------------------------------------------------------------------

enum class PortDirection : uint8_t { kInput, kOutput };

// One port of an operator: its position in the contract's input (or output) list, name, type,
// symbolic shape written as comma-separated dims ("E, N, 6*N"; "" = any shape) and doc.
template <PortDirection Dir>
struct PortDecl {
  int index = 0;
  std::string_view name{};
  std::string_view type_key{};
  std::string_view shape{};
  std::string_view doc{};
  bool is_optional = false;

  static constexpr PortDecl f32(int index, std::string_view name, std::string_view shape,
                                std::string_view doc) {
    return {index, name, kTypeTensorF32, shape, doc, false};
  }
  static constexpr PortDecl i32(int index, std::string_view name, std::string_view shape,
                                std::string_view doc) {
    return {index, name, kTypeTensorI32, shape, doc, false};
  }
  static constexpr PortDecl scalar(int index, std::string_view name, std::string_view doc) {
    return {index, name, kTypeScalarF64, "", doc, false};
  }
  static constexpr PortDecl metrics(int index, std::string_view name, std::string_view doc) {
    return {index, name, kTypeMetrics, "", doc, false};
  }
  // An input that may stay unconnected (the operator sees has_input false).
  constexpr PortDecl optional() const requires(Dir == PortDirection::kInput) {
    PortDecl p = *this;
    p.is_optional = true;
    return p;
  }
  PortSpec spec() const;
};
using In = PortDecl<PortDirection::kInput>;
using Out = PortDecl<PortDirection::kOutput>;

// "E, N, 6*N" -> {"E", "N", "6*N"}; "" -> {}.
std::vector<std::string> split_shape(std::string_view shape);

// ---- parameters -----------------------------------------------------------------------------

// C++ type read by ctx.param() -> parameter kind and the constexpr form of its default.
template <class T>
struct ParamTraits;
template <>
struct ParamTraits<int64_t> {
  static constexpr ParamKind kKind = ParamKind::kInt;
  using Stored = int64_t;
};
template <>
struct ParamTraits<double> {
  static constexpr ParamKind kKind = ParamKind::kFloat;
  using Stored = double;
};
template <>
struct ParamTraits<bool> {
  static constexpr ParamKind kKind = ParamKind::kBool;
  using Stored = bool;
};
template <>
struct ParamTraits<std::string> {
  static constexpr ParamKind kKind = ParamKind::kString;
  using Stored = std::string_view;
};
template <>
struct ParamTraits<std::vector<int64_t>> {
  static constexpr ParamKind kKind = ParamKind::kIntArray;
  using Stored = FixedList<int64_t, 8>;
};
template <>
struct ParamTraits<std::vector<double>> {
  static constexpr ParamKind kKind = ParamKind::kFloatArray;
  using Stored = FixedList<double, 8>;
};
template <>
struct ParamTraits<nlohmann::json> {
  static constexpr ParamKind kKind = ParamKind::kJson;
  using Stored = std::string_view;  // the default as JSON text
};

using Choices = FixedList<std::string_view, 8>;

// One parameter: name, default (absent when required), inclusive range (numbers and array
// elements), allowed string values, doc. Build with int_param(...) etc. and refine with
// .range / .at_least / .one_of / .required.
template <class T>
struct Param {
  using Stored = typename ParamTraits<T>::Stored;
  static constexpr ParamKind kKind = ParamTraits<T>::kKind;

  std::string_view name{};
  Stored default_value{};
  std::string_view doc{};
  bool has_default = true;
  std::optional<double> min{};
  std::optional<double> max{};
  Choices choices{};

  constexpr Param range(double lo, double hi) const {
    Param p = *this;
    p.min = lo;
    p.max = hi;
    return p;
  }
  constexpr Param at_least(double lo) const {
    Param p = *this;
    p.min = lo;
    return p;
  }
  constexpr Param one_of(Choices values) const {
    Param p = *this;
    p.choices = values;
    return p;
  }
  // No default: the pipeline must set it.
  constexpr Param required() const {
    Param p = *this;
    p.has_default = false;
    return p;
  }
  ParamSpec spec() const;
};

constexpr Param<int64_t> int_param(std::string_view name, int64_t def, std::string_view doc) {
  return {name, def, doc};
}
constexpr Param<double> float_param(std::string_view name, double def, std::string_view doc) {
  return {name, def, doc};
}
constexpr Param<bool> bool_param(std::string_view name, bool def, std::string_view doc) {
  return {name, def, doc};
}
constexpr Param<std::string> string_param(std::string_view name, std::string_view def,
                                          std::string_view doc) {
  return {name, def, doc};
}
// A string that must be one of `choices`.
constexpr Param<std::string> choice_param(std::string_view name, std::string_view def,
                                          Choices choices, std::string_view doc) {
  return string_param(name, def, doc).one_of(choices);
}
constexpr Param<std::vector<int64_t>> int_array_param(std::string_view name,
                                                      FixedList<int64_t, 8> def,
                                                      std::string_view doc) {
  return {name, def, doc};
}
constexpr Param<std::vector<double>> float_array_param(std::string_view name,
                                                       FixedList<double, 8> def,
                                                       std::string_view doc) {
  return {name, def, doc};
}
// Any JSON value; `default_json` is its text ("{}", "[1, 2]"). Malformed text is refused at
// registration.
constexpr Param<nlohmann::json> json_param(std::string_view name, std::string_view default_json,
                                           std::string_view doc) {
  return {name, default_json, doc};
}

// ---- resource uses --------------------------------------------------------------------------

// A resource slot the operator touches (see ResourceUse).
struct Uses {
  std::string_view slot{};
  std::string_view type_key{};  // "*" accepts any type
  Access access = Access::kRead;
  std::string_view doc{};
  ResourceUse spec() const;
};

// ---- lists and the contract -----------------------------------------------------------------

inline PortSpec to_spec(const PortSpec& p) {
  return p;
}
template <PortDirection Dir>
PortSpec to_spec(const PortDecl<Dir>& p) {
  return p.spec();
}
inline ParamSpec to_spec(const ParamSpec& p) {
  return p;
}
template <class T>
ParamSpec to_spec(const Param<T>& p) {
  return p.spec();
}
inline ResourceUse to_spec(const ResourceUse& r) {
  return r;
}
inline ResourceUse to_spec(const Uses& r) {
  return r.spec();
}

// Contract lists from declarations (Param<T> of any T and ParamSpec may be mixed).
std::vector<PortSpec> inputs_of(std::initializer_list<In> ports);
std::vector<PortSpec> outputs_of(std::initializer_list<Out> ports);
template <class... P>
std::vector<ParamSpec> params_of(const P&... params) {
  return {to_spec(params)...};
}
template <class... U>
std::vector<ResourceUse> uses_of(const U&... uses) {
  return {to_spec(uses)...};
}

// An operator contract in one expression:
//   return ContractBuilder("env.step", "doc").inputs({kActions}).outputs({kReward})
//       .params(kSeedOffset).uses(kEnv).shardable().bind(env_shapes());
class ContractBuilder {
 public:
  ContractBuilder(std::string name, std::string doc) {
    c_.name = std::move(name);
    c_.doc = std::move(doc);
  }
  ContractBuilder& inputs(std::initializer_list<In> ports) {
    c_.inputs = inputs_of(ports);
    return *this;
  }
  ContractBuilder& outputs(std::initializer_list<Out> ports) {
    c_.outputs = outputs_of(ports);
    return *this;
  }
  template <class... P>
  ContractBuilder& params(const P&... ps) {
    c_.params = params_of(ps...);
    return *this;
  }
  template <class... U>
  ContractBuilder& uses(const U&... us) {
    c_.resources = uses_of(us...);
    return *this;
  }
  ContractBuilder& shardable(bool s = true) {
    c_.shardable = s;
    return *this;
  }
  ContractBuilder& bind(ShapeBinder b) {
    c_.bind = std::move(b);
    return *this;
  }
  operator OperatorContract() const { return c_; }  // NOLINT: the builder's purpose
  const OperatorContract& contract() const { return c_; }

 private:
  OperatorContract c_;
};

}  // namespace mf
