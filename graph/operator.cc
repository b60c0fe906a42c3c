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

Status open_operator(Operator& op, OpenContext& ctx) {
  Status st = op.open(ctx);
  if (!ctx.lookup_status().ok()) return ctx.lookup_status();
  return st;
}

namespace {

const nlohmann::json& null_json() {
  static const nlohmann::json kNull;
  return kNull;
}

template <class Spec, class NameOf>
std::string names_of(const std::vector<Spec>& specs, NameOf name_of) {
  if (specs.empty()) return "none";
  std::string out;
  for (const Spec& s : specs) out += (out.empty() ? "" : ", ") + name_of(s);
  return out;
}

std::string port_names(const std::vector<PortSpec>& ports) {
  return names_of(ports, [](const PortSpec& p) { return "'" + p.name + "'"; });
}

// "" when the handle names the contract's port at its index, else what is wrong.
template <PortDirection Dir>
std::string check_handle(const PortDecl<Dir>& p, const std::vector<PortSpec>& ports,
                         const char* what) {
  const bool at = p.index >= 0 && static_cast<size_t>(p.index) < ports.size();
  if (at && ports[static_cast<size_t>(p.index)].name == p.name) return "";
  return std::string(what) + " port '" + std::string(p.name) + "' (index " +
         std::to_string(p.index) + ") is not in the contract" +
         (at ? " at that index (it holds '" + ports[static_cast<size_t>(p.index)].name + "')"
             : "") +
         "; " + what + "s: " + port_names(ports);
}

}  // namespace

// The framework's open() call site prefixes node and operator (executor: "opening graph 'g':
// node 'n' (op)"), so the message says only what did not resolve and what would have.
void OpenContext::fail(std::string message) const {
  if (lookup_error_.ok()) lookup_error_ = Status::error(std::move(message));
}

Status OpenContext::unknown_slot(std::string_view slot) const {
  return Status::error(
      "resource slot '" + std::string(slot) + "' is not declared by the contract; slots: " +
      names_of(b_->contract->resources, [](const ResourceUse& r) { return "'" + r.slot + "'"; }));
}

bool OpenContext::has_input(const In& p) const {
  std::string m = check_handle(p, b_->contract->inputs, "input");
  if (m.empty()) return NodeContext::has_input(p.index);
  fail(std::move(m));
  return false;
}

const Value& OpenContext::in_value(const In& p) const {
  std::string m = check_handle(p, b_->contract->inputs, "input");
  if (m.empty() && NodeContext::has_input(p.index)) return NodeContext::in_value(p.index);
  fail(m.empty() ? "optional input '" + std::string(p.name) + "' is read but not connected"
                 : std::move(m));
  return scratch_;
}

Value& OpenContext::out_value(const Out& p) {
  std::string m = check_handle(p, b_->contract->outputs, "output");
  if (m.empty()) return NodeContext::out_value(p.index);
  fail(std::move(m));
  return scratch_;
}

const Tensor& OpenContext::in(std::string_view name) const {
  const int i = b_->contract->input_index(name);
  if (i < 0) {
    fail("input port '" + std::string(name) +
         "' is not in the contract; inputs: " + port_names(b_->contract->inputs));
    return scratch_.tensor;
  }
  return NodeContext::in(i);
}

Tensor& OpenContext::out(std::string_view name) {
  const int i = b_->contract->output_index(name);
  if (i < 0) {
    fail("output port '" + std::string(name) +
         "' is not in the contract; outputs: " + port_names(b_->contract->outputs));
    return scratch_.tensor;
  }
  return NodeContext::out(i);
}

const nlohmann::json* OpenContext::find_param(std::string_view name, ParamKind kind,
                                              bool numeric_ok) const {
  const ParamSpec* spec = b_->contract->find_param(name);
  if (spec == nullptr) {
    fail("parameter '" + std::string(name) + "' is not in the contract; parameters: " +
         names_of(b_->contract->params, [](const ParamSpec& p) { return "'" + p.name + "'"; }));
    return nullptr;
  }
  const bool numeric = kind == ParamKind::kFloat && spec->kind == ParamKind::kInt;
  if (spec->kind != kind && !(numeric_ok && numeric)) {
    fail("parameter '" + std::string(name) + "' is " + std::string(param_kind_name(spec->kind)) +
         ", read as " + std::string(param_kind_name(kind)));
    return nullptr;
  }
  if (b_->params == nullptr) return nullptr;
  auto it = b_->params->find(name);
  return it == b_->params->end() ? nullptr : &*it;
}

namespace {
template <class T>
T number_or_zero(const nlohmann::json* v) {
  return v != nullptr && v->is_number() ? v->get<T>() : T{};
}
template <class T>
std::vector<T> numbers_of(const nlohmann::json* v) {
  std::vector<T> out;
  if (v != nullptr && v->is_array())
    for (const auto& e : *v)
      if (e.is_number()) out.push_back(e.get<T>());
  return out;
}
}  // namespace

int64_t OpenContext::param_int(std::string_view name) const {
  return number_or_zero<int64_t>(find_param(name, ParamKind::kInt, false));
}
double OpenContext::param_double(std::string_view name) const {
  return number_or_zero<double>(find_param(name, ParamKind::kFloat, true));
}
bool OpenContext::param_bool(std::string_view name) const {
  const auto* v = find_param(name, ParamKind::kBool, false);
  return v != nullptr && v->is_boolean() && v->get<bool>();
}
std::string OpenContext::param_string(std::string_view name) const {
  const auto* v = find_param(name, ParamKind::kString, false);
  return v != nullptr && v->is_string() ? v->get<std::string>() : std::string();
}
const nlohmann::json& OpenContext::param_json(std::string_view name) const {
  const auto* v = find_param(name, ParamKind::kJson, false);
  return v != nullptr ? *v : null_json();
}
std::vector<int64_t> OpenContext::param_int_array(std::string_view name) const {
  return numbers_of<int64_t>(find_param(name, ParamKind::kIntArray, false));
}
std::vector<double> OpenContext::param_double_array(std::string_view name) const {
  return numbers_of<double>(find_param(name, ParamKind::kFloatArray, false));
}

int64_t OpenContext::param(const Param<int64_t>& p) const {
  return param_int(p.name);
}
double OpenContext::param(const Param<double>& p) const {
  return number_or_zero<double>(find_param(p.name, ParamKind::kFloat, false));
}
bool OpenContext::param(const Param<bool>& p) const {
  return param_bool(p.name);
}
std::string OpenContext::param(const Param<std::string>& p) const {
  return param_string(p.name);
}
std::vector<int64_t> OpenContext::param(const Param<std::vector<int64_t>>& p) const {
  return param_int_array(p.name);
}
std::vector<double> OpenContext::param(const Param<std::vector<double>>& p) const {
  return param_double_array(p.name);
}
const nlohmann::json& OpenContext::param(const Param<nlohmann::json>& p) const {
  return param_json(p.name);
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
