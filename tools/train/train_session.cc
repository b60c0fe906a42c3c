#include "tools/train/train_session.h"

#include <chrono>
#include <cmath>
#include <map>

#include "graph/report.h"
#include "tools/train/checkpoint.h"

namespace mf::train {

Result<std::unique_ptr<TrainSession>> TrainSession::create(std::shared_ptr<const Pipeline> pipeline,
                                                           const SessionOptions& options) {
  if (!pipeline) return Status::error("no pipeline");
  RuntimeOptions ro;
  ro.threads = options.threads;
  ro.executor = options.executor;
  ro.collective = options.collective;
  auto rt = Runtime::create(pipeline, ro);
  if (!rt.ok()) return rt.status();
  std::unique_ptr<TrainSession> s(new TrainSession());
  s->check_finite_ = options.check_finite;
  const PipelineSchedule& sched = pipeline->schedule;
  s->writes_.resize(pipeline->graphs.size());
  for (const auto& e : sched.episode)
    if (e.repeat == 1) s->writes_[static_cast<size_t>(e.graph)].update = true;
  for (const auto& every : sched.every)
    for (const auto& e : every.run) s->writes_[static_cast<size_t>(e.graph)].update = true;
  for (size_t g = 0; g < pipeline->graphs.size(); ++g) {
    GraphWrites& w = s->writes_[g];
    for (const NodeSpec& n : pipeline->graphs[g].nodes)
      for (size_t r = 0; r < n.resources.size() && r < n.contract().resources.size(); ++r) {
        if (n.contract().resources[r].access != Access::kWrite || n.resources[r] < 0) continue;
        bool seen = false;
        for (const auto& [ri, node] : w.resources) seen = seen || ri == n.resources[r];
        if (!seen) w.resources.emplace_back(n.resources[r], n.id);
      }
  }
  s->pipeline_ = std::move(pipeline);
  s->runtime_ = std::move(rt.value());
  return s;
}

namespace {

// "nan" / "inf" / "-inf" of a non-finite value.
std::string non_finite_name(double v) {
  return std::isnan(v) ? "nan" : v > 0 ? "inf" : "-inf";
}

}  // namespace

Status TrainSession::check_finite_after(int graph, int64_t step) const {
  const GraphInstance& gi = runtime_->graph(graph);
  const GraphSpec& spec = gi.spec();
  const int64_t tick = runtime_->ticks() - 1;
  auto where = [&]() {
    return " at tick " + std::to_string(tick) + " (schedule episode " + std::to_string(next_) +
           ", graph '" + spec.name + "' step " + std::to_string(step) + ")";
  };
  for (size_t n = 0; n < gi.size(); ++n) {
    const std::vector<Value>& outs = gi.outputs(static_cast<int>(n));
    for (size_t o = 0; o < outs.size(); ++o) {
      const Value& v = outs[o];
      std::string bad;
      if (v.kind == ValueKind::kTensor) {
        bad = describe_non_finite(v.tensor);
      } else if (v.kind == ValueKind::kScalar && !std::isfinite(v.scalar)) {
        bad = non_finite_name(v.scalar);
      }
      if (bad.empty()) continue;
      const NodeSpec& node = spec.nodes[n];
      const std::string port =
          o < node.contract().outputs.size() ? node.contract().outputs[o].name : std::to_string(o);
      return Status::error("numerical fault: node '" + node.id + "' of graph '" + spec.name +
                           "' output '" + port + "' holds " + bad + where());
    }
  }
  const GraphWrites& w = writes_[static_cast<size_t>(graph)];
  if (!w.update) return Status();
  for (const auto& [ri, node] : w.resources) {
    const std::string& name = pipeline_->resources[static_cast<size_t>(ri)].name;
    const Resource* r = runtime_->resource(name);
    if (r == nullptr) continue;
    StateDict d;
    MF_RETURN_IF_ERROR(r->save_state(d));
    for (const auto& [tensor, t] : d.tensors) {
      const std::string bad = describe_non_finite(t);
      if (bad.empty()) continue;
      return Status::error("numerical fault: resource '" + name + "' tensor '" + tensor +
                           "' holds " + bad + " after an update by node '" + node + "'" + where());
    }
  }
  return Status();
}

int64_t TrainSession::total_episodes() const {
  return pipeline_->schedule.episodes;
}

Status TrainSession::run_episode() {
  if (done())
    return Status::error("the schedule is finished (" + std::to_string(total_episodes()) +
                         " episodes)");
  const auto t0 = std::chrono::steady_clock::now();
  Status st = check_finite_
                  ? runtime_->run_episode(
                        next_, [this](int g, int64_t step) { return check_finite_after(g, step); })
                  : runtime_->run_episode(next_);
  train_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!st.ok()) return st.with_prefix("schedule episode " + std::to_string(next_));
  ++next_;
  return Status();
}

Counters TrainSession::counters() const {
  std::map<std::string, int64_t> c;
  for (const auto& rs : pipeline_->resources) {
    const Resource* r = runtime_->resource(rs.name);
    if (const auto* src = interface_cast<CounterSource>(r)) src->add_counters(c);
  }
  Counters out;
  out.env_steps = c["env_steps"];
  out.agent_steps = c["agent_steps"];
  out.gradient_steps = c["gradient_steps"];
  out.episodes = c["episodes"];
  return out;
}

Status TrainSession::save_state(StateDict& out, const StateDict* extra) const {
  MF_RETURN_IF_ERROR(runtime_->save_state(out));
  StateDict s;
  s.ints["next_episode"] = next_;
  s.ints["ticks"] = runtime_->ticks();
  s.scalars["train_seconds"] = train_seconds_;
  s.strings["pipeline"] = pipeline_->name;
  out.merge_prefixed("session", s);
  if (extra) out.merge_prefixed("run", *extra);
  return Status();
}

Status TrainSession::load_state(const StateDict& in, StateDict* extra) {
  const StateDict s = in.sub("session");
  auto ne = s.ints.find("next_episode");
  auto tk = s.ints.find("ticks");
  if (ne == s.ints.end() || tk == s.ints.end())
    return Status::error("the state has no session entries (session.next_episode, session.ticks)");
  if (ne->second < 0 || ne->second > total_episodes())
    return Status::error("the state is at schedule episode " + std::to_string(ne->second) +
                         ", outside this pipeline's " + std::to_string(total_episodes()));
  MF_RETURN_IF_ERROR(runtime_->load_state(in));
  next_ = ne->second;
  runtime_->set_ticks(tk->second);
  auto ts = s.scalars.find("train_seconds");
  train_seconds_ = ts == s.scalars.end() ? 0.0 : ts->second;
  if (extra) *extra = in.sub("run");
  return Status();
}

Status TrainSession::save_checkpoint(const std::string& path, const StateDict* extra) const {
  StateDict d;
  MF_RETURN_IF_ERROR(save_state(d, extra));
  return write_checkpoint(path, d);
}

Status TrainSession::load_checkpoint(const std::string& path, StateDict* extra) {
  auto d = read_checkpoint(path);
  if (!d.ok()) return d.status();
  return load_state(d.value(), extra).with_prefix("checkpoint '" + path + "'");
}

Result<SwapReport> TrainSession::swap_with(const Runtime::SwapFn& swap) {
  return runtime_->swap_with(swap);
}

namespace {

void rename_in(nlohmann::json& j, const std::string& from, const std::string& to,
               const Registry* registry) {
  if (j.is_object()) {
    for (const char* key : {"type", "op"}) {
      auto it = j.find(key);
      if (it == j.end() || !it->is_string()) continue;
      const std::string v = it->get<std::string>();
      if (v.rfind(from + ".", 0) != 0) continue;
      const std::string renamed = to + v.substr(from.size());
      *it = renamed;
      // Parameters the new entry does not know (e.g. IPPO's critic agent_id) are dropped.
      auto params = j.find("params");
      if (registry == nullptr || params == j.end() || !params->is_object()) continue;
      const std::vector<ParamSpec>* specs = nullptr;
      if (std::string(key) == "op") {
        if (const OperatorEntry* e = registry->find_operator(renamed)) specs = &e->contract.params;
      } else if (const ResourceEntry* e = registry->find_resource(renamed)) {
        specs = &e->contract.params;
      }
      if (specs == nullptr) continue;
      for (auto p = params->begin(); p != params->end();) {
        bool known = false;
        for (const ParamSpec& ps : *specs) known = known || ps.name == p.key();
        p = known ? std::next(p) : params->erase(p);
      }
    }
    for (auto& [k, v] : j.items())
      if (v.is_structured()) rename_in(v, from, to, registry);
  } else if (j.is_array()) {
    for (auto& x : j) rename_in(x, from, to, registry);
  }
}

bool same_state(const StateDict& a, const StateDict& b) {
  if (a.tensors.size() != b.tensors.size() || a.scalars != b.scalars || a.ints != b.ints)
    return false;
  for (const auto& [k, t] : a.tensors) {
    auto it = b.tensors.find(k);
    if (it == b.tensors.end() || !t.bitwise_equal(it->second)) return false;
  }
  return true;
}

}  // namespace

nlohmann::json rename_plugin(const nlohmann::json& pipeline, const std::string& from,
                             const std::string& to, const Registry* registry) {
  nlohmann::json j = pipeline;
  rename_in(j, from, to, registry);
  if (j.contains("plugins") && j["plugins"].is_array())
    for (auto& p : j["plugins"])
      if (p.is_string() && p.get<std::string>() == from) p = to;
  return j;
}

std::string SwapLine::text() const {
  if (what.rfind("node ", 0) == 0) return what + ": operator swapped";
  if (what.rfind("resource ", 0) != 0) return what;
  if (stateless) return what + ": swapped (no state)";
  return what + (kept ? ": kept (state carried)" : ": rebuilt (inputs differ)");
}

Result<std::vector<SwapLine>> swap_plugin(TrainSession& session, PluginLoader& loader,
                                          const std::string& from, const std::string& to) {
  Runtime& rt = session.runtime();
  const Pipeline& p = session.pipeline();
  // Resource states before the swap (the runtime's pipeline keeps its original names).
  std::map<std::string, StateDict> before;
  for (const auto& rs : p.resources) {
    StateDict d;
    MF_RETURN_IF_ERROR(rt.resource(rs.name)->save_state(d));
    before[rs.name] = std::move(d);
  }
  auto report = session.swap_with([&](SwapTarget& target, const TickInfo& tick) {
    return loader.hot_swap(from, to, target, tick);
  });
  if (!report.ok()) return report.status().with_prefix("swap " + from + " -> " + to);
  std::vector<SwapLine> lines;
  for (const std::string& r : report.value().resources) {
    SwapLine l;
    const std::string name = r.substr(0, r.find(':'));
    l.what = "resource '" + name + "'" + r.substr(r.find(':'));
    StateDict after;
    if (Resource* res = rt.resource(name)) MF_RETURN_IF_ERROR(res->save_state(after));
    const StateDict& b = before[name];
    l.stateless = b.empty() && after.empty();
    StateDict b2 = b, a2 = after;  // counters and kind tags are not weights
    b2.strings.clear();
    a2.strings.clear();
    l.kept = same_state(b2, a2);
    lines.push_back(std::move(l));
  }
  for (const std::string& n : report.value().nodes) lines.push_back(SwapLine{"node " + n});
  for (const std::string& w : report.value().warnings)
    lines.push_back(SwapLine{"warning: " + w, false, true});
  return lines;
}

}  // namespace mf::train
