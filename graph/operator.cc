#include "graph/operator.h"

namespace mf {

Operator::~Operator() = default;
Status Operator::finish(ProcessContext&) {
  return Status();
}
Status Operator::close() {
  return Status();
}
Status Operator::save_state(StateDict&) const {
  return Status();
}
Status Operator::load_state(const StateDict&) {
  return Status();
}

namespace {
const nlohmann::json& param_at(const nlohmann::json* params, std::string_view name) {
  static const nlohmann::json kNull;
  if (params == nullptr) return kNull;
  auto it = params->find(name);
  return it == params->end() ? kNull : *it;
}
}  // namespace

int64_t NodeContext::param_int(std::string_view name) const {
  const auto& v = param_at(b_->params, name);
  return v.is_number() ? v.get<int64_t>() : 0;
}
double NodeContext::param_double(std::string_view name) const {
  const auto& v = param_at(b_->params, name);
  return v.is_number() ? v.get<double>() : 0.0;
}
bool NodeContext::param_bool(std::string_view name) const {
  const auto& v = param_at(b_->params, name);
  return v.is_boolean() ? v.get<bool>() : false;
}
std::string NodeContext::param_string(std::string_view name) const {
  const auto& v = param_at(b_->params, name);
  return v.is_string() ? v.get<std::string>() : std::string();
}
const nlohmann::json& NodeContext::param_json(std::string_view name) const {
  return param_at(b_->params, name);
}
std::vector<int64_t> NodeContext::param_int_array(std::string_view name) const {
  std::vector<int64_t> out;
  const auto& v = param_at(b_->params, name);
  if (v.is_array())
    for (const auto& e : v)
      if (e.is_number()) out.push_back(e.get<int64_t>());
  return out;
}
std::vector<double> NodeContext::param_double_array(std::string_view name) const {
  std::vector<double> out;
  const auto& v = param_at(b_->params, name);
  if (v.is_array())
    for (const auto& e : v)
      if (e.is_number()) out.push_back(e.get<double>());
  return out;
}

Resource* NodeContext::resource_base(std::string_view slot) const {
  const auto& rs = b_->contract->resources;
  for (size_t i = 0; i < rs.size(); ++i)
    if (rs[i].slot == slot) return i < b_->resources.size() ? b_->resources[i] : nullptr;
  return nullptr;
}

int64_t NodeContext::symbol(std::string_view name) const {
  auto v = b_->symbols.find(name);
  return v ? *v : 0;
}

Status OpenContext::allocate_output(int i) {
  if (!static_output_known(i))
    return Status::error("output '" + b_->contract->outputs[static_cast<size_t>(i)].name +
                         "' has no static shape");
  Value& v = out_value(i);
  DType dt = DType::kF32;
  dtype_of(b_->contract->outputs[static_cast<size_t>(i)].type_key, &dt);
  v.kind = ValueKind::kTensor;
  v.tensor.resize(dt, static_output_shape(i));
  return Status();
}

}  // namespace mf
