#include "graph/testing/harness.h"

#include <fstream>
#include <sstream>

#include "graph/core/core_ops.h"
#include "graph/testing/testing_ops.h"

namespace mf::testing {

using nlohmann::json;

Registry& test_registry() {
  static Registry* reg = [] {
    auto* r = new Registry();
    (void)register_core_operators(*r);
    (void)register_testing_operators(*r);
    return r;
  }();
  return *reg;
}

std::optional<json> read_json_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) return std::nullopt;
  std::stringstream ss;
  ss << f.rdbuf();
  Diagnostics d;
  return parse_json_text(ss.str(), path, d);
}

bool replace_node(json& p, const std::string& graph, const std::string& id, const std::string& op,
                  const json& params, bool keep_uses) {
  if (!p.contains("graphs") || !p["graphs"].contains(graph)) return false;
  for (auto& n : p["graphs"][graph]) {
    if (n.value("id", "") != id) continue;
    n["op"] = op;
    n["params"] = params;
    if (!keep_uses) n.erase("uses");
    return true;
  }
  return false;
}

OperatorHarness::OperatorHarness(std::string op, json params, Registry* registry)
    : op_(std::move(op)),
      params_(std::move(params)),
      registry_(registry ? registry : &test_registry()) {
  static int counter = 0;
  id_ = "h" + std::to_string(counter++);
}

std::string OperatorHarness::feed_key(const std::string& port) const {
  return "harness." + id_ + "." + port;
}

OperatorHarness& OperatorHarness::input(const std::string& port, const Tensor& t) {
  inputs_.emplace_back(port, t);
  return *this;
}
OperatorHarness& OperatorHarness::resource(const std::string& slot, const std::string& type,
                                           json params) {
  resources_.emplace_back(slot, type, std::move(params));
  return *this;
}
OperatorHarness& OperatorHarness::threads(int t) {
  threads_ = t;
  return *this;
}
OperatorHarness& OperatorHarness::block_rows(int64_t rows) {
  block_rows_ = rows;
  return *this;
}
OperatorHarness& OperatorHarness::serial(bool s) {
  serial_ = s;
  return *this;
}
OperatorHarness& OperatorHarness::seed(uint64_t s) {
  seed_ = s;
  return *this;
}

json OperatorHarness::pipeline_json() const {
  json nodes = json::array();
  json in = json::object();
  for (const auto& [port, t] : inputs_) {
    const std::string fid = "feed_" + port;
    nodes.push_back({{"id", fid},
                     {"op", t.dtype() == DType::kF32 ? "testing.feed" : "testing.feed_i32"},
                     {"params", {{"key", feed_key(port)}}}});
    in[port] = fid + ".out";
  }
  json res = json::object();
  json uses = json::object();
  for (const auto& [slot, type, params] : resources_) {
    res[slot] = {{"type", type}, {"params", params}};
    uses[slot] = slot;
  }
  nodes.push_back({{"id", "op"}, {"op", op_}, {"in", in}, {"params", params_}, {"uses", uses}});
  return json{{"pipeline", "harness"},     {"seed", seed_},    {"threads", threads_},
              {"block_rows", block_rows_}, {"resources", res}, {"graphs", {{"main", nodes}}}};
}

Status OperatorHarness::build() {
  for (const auto& [port, t] : inputs_) set_feed(feed_key(port), t);
  LoadResult r = load_pipeline_json(pipeline_json(), *registry_);
  diagnostics_ = r.diagnostics;
  if (!r.ok())
    return Status::error("harness pipeline is invalid:\n" + format_diagnostics(r.diagnostics));
  RuntimeOptions opt;
  opt.executor = serial_ ? ExecutorKind::kSerial : ExecutorKind::kTbb;
  auto rt = Runtime::create(r.pipeline, opt);
  if (!rt.ok()) return rt.status();
  runtime_ = std::move(rt.value());
  return Status();
}

Status OperatorHarness::run(int64_t ticks) {
  if (!runtime_) MF_RETURN_IF_ERROR(build());
  for (int64_t i = 0; i < ticks; ++i) MF_RETURN_IF_ERROR(runtime_->run_graph("main", 0, step_++));
  return Status();
}

void OperatorHarness::set_input(const std::string& port, const Tensor& t) {
  set_feed(feed_key(port), t);
}

const Value& OperatorHarness::output_value(const std::string& port) const {
  static const Value kEmpty;
  if (!runtime_) return kEmpty;
  const Value* v = runtime_->output("main", "op", port);
  return v ? *v : kEmpty;
}

Result<Taps> run_and_tap(const json& pipeline, const RunSpec& spec, Registry* registry) {
  Registry& reg = registry ? *registry : test_registry();
  LoadOptions lo = spec.load;
  lo.threads = spec.threads;
  LoadResult r = load_pipeline_json(pipeline, reg, lo, "", spec.dir);
  if (!r.ok()) return Status::error("invalid pipeline:\n" + format_diagnostics(r.diagnostics));
  RuntimeOptions opt;
  opt.executor = spec.executor;
  auto rt = Runtime::create(r.pipeline, opt);
  if (!rt.ok()) return rt.status();
  Runtime& runtime = *rt.value();
  Taps taps;
  std::vector<std::pair<std::string, const Value*>> ports;
  for (const auto& t : spec.taps) {
    auto slash = t.find('/');
    auto dot = t.rfind('.');
    if (slash == std::string::npos || dot == std::string::npos || dot < slash)
      return Status::error("tap '" + t + "' must be graph/node.port");
    const Value* v =
        runtime.output(t.substr(0, slash), t.substr(slash + 1, dot - slash - 1), t.substr(dot + 1));
    if (v == nullptr) return Status::error("tap '" + t + "' names no output");
    ports.emplace_back(t, v);
  }
  Status st = runtime.run_schedule([&](int64_t ep) {
    for (const auto& [name, v] : ports) taps[name + "@" + std::to_string(ep)].copy_from(*v);
    return Status();
  });
  if (!st.ok()) return st;
  return taps;
}

std::string compare_taps(const Taps& a, const Taps& b) {
  if (a.size() != b.size())
    return "tap counts differ: " + std::to_string(a.size()) + " vs " + std::to_string(b.size());
  for (const auto& [k, v] : a) {
    auto it = b.find(k);
    if (it == b.end()) return "tap '" + k + "' missing on the right";
    if (!v.bitwise_equal(it->second)) return "tap '" + k + "' differs";
  }
  return "";
}

}  // namespace mf::testing
