#include "graph/contract_builder.h"

namespace mf {

std::vector<std::string> split_shape(std::string_view shape) {
  std::vector<std::string> dims;
  size_t start = 0;
  while (start < shape.size()) {
    size_t comma = shape.find(',', start);
    if (comma == std::string_view::npos) comma = shape.size();
    std::string_view d = shape.substr(start, comma - start);
    while (!d.empty() && d.front() == ' ') d.remove_prefix(1);
    while (!d.empty() && d.back() == ' ') d.remove_suffix(1);
    dims.emplace_back(d);  // an empty dim stays and is refused as malformed at registration
    start = comma + 1;
  }
  return dims;
}

template <PortDirection Dir>
PortSpec PortDecl<Dir>::spec() const {
  PortSpec p;
  p.name = std::string(name);
  p.type_key = std::string(type_key);
  p.shape = split_shape(shape);
  p.doc = std::string(doc);
  p.optional = is_optional;
  p.declared_index = index;
  return p;
}
template struct PortDecl<PortDirection::kInput>;
template struct PortDecl<PortDirection::kOutput>;

namespace {
template <class Stored>
nlohmann::json default_json(const Stored& v) {
  return nlohmann::json(v);
}
template <class T, size_t N>
nlohmann::json default_json(const FixedList<T, N>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (const T& e : v) a.push_back(e);
  return a;
}
}  // namespace

template <class T>
ParamSpec Param<T>::spec() const {
  ParamSpec p;
  p.name = std::string(name);
  p.kind = kKind;
  if (has_default) {
    if constexpr (std::is_same_v<T, nlohmann::json>) {
      // Malformed text stays a discarded value, which check_contract refuses.
      p.default_value = nlohmann::json::parse(default_value, nullptr, false);
    } else {
      p.default_value = default_json(default_value);
    }
  }
  p.min = min;
  p.max = max;
  for (std::string_view c : choices) p.choices.emplace_back(std::string(c));
  p.doc = std::string(doc);
  return p;
}
template struct Param<int64_t>;
template struct Param<double>;
template struct Param<bool>;
template struct Param<std::string>;
template struct Param<std::vector<int64_t>>;
template struct Param<std::vector<double>>;
template struct Param<nlohmann::json>;

ResourceUse Uses::spec() const {
  return ResourceUse{std::string(slot), std::string(type_key), access, std::string(doc)};
}

std::vector<PortSpec> inputs_of(std::initializer_list<In> ports) {
  std::vector<PortSpec> out;
  out.reserve(ports.size());
  for (const In& p : ports) out.push_back(p.spec());
  return out;
}

std::vector<PortSpec> outputs_of(std::initializer_list<Out> ports) {
  std::vector<PortSpec> out;
  out.reserve(ports.size());
  for (const Out& p : ports) out.push_back(p.spec());
  return out;
}

}  // namespace mf
