#include "graph/runtime.h"

#include <cstdio>
#include <exception>
#include <fstream>
#include <iomanip>
#include <utility>

#include "graph/resource_deps.h"

namespace mf {

Result<std::unique_ptr<Runtime>> Runtime::create(std::shared_ptr<const Pipeline> pipeline,
                                                 const RuntimeOptions& options) {
  if (!pipeline) return Status::error("no pipeline");
  std::unique_ptr<Runtime> rt(new Runtime());
  rt->pipeline_ = pipeline;
  const Pipeline& p = *pipeline;
  rt->threads_ = options.threads.value_or(p.threads);
  if (rt->threads_ < 1) rt->threads_ = 1;
  rt->collective_ = options.collective;
  if (options.trace) {
    rt->trace_ = std::make_unique<TraceRecorder>(rt->threads_ + 1);
    rt->trace_->reserve(options.trace_reserve);
  }
  // Resources in dependency order (validation refused cycles; this defends anyway); with no
  // dependencies that is name order. Slots stay indexed like p.resources.
  auto order = resource_open_order(p);
  if (!order.ok()) return order.status();
  const size_t nres = p.resources.size();
  rt->resources_.resize(nres);
  rt->resource_contexts_.resize(nres);
  rt->resource_entries_.resize(nres);
  rt->resource_open_.assign(nres, false);
  for (int ri : order.value()) {
    const ResourceSpec& rs = p.resources[static_cast<size_t>(ri)];
    ResourceContext ctx;
    ctx.name = rs.name;
    ctx.type_key = rs.type;
    ctx.params = &rs.params;
    ctx.seed = p.seed;
    ctx.threads = rt->threads_;
    ctx.collective = options.collective.get();
    ctx.pipeline_name = p.name;
    ctx.pipeline_dir = p.dir;
    ctx.pipeline = &p.canonical;
    const std::string prefix = "resource '" + rs.name + "' (" + rs.type + ")";
    for (const auto& dep : rs.entry->contract.dependencies) {
      BoundDependency b;
      b.param = dep.param;
      b.capability = dep.capability;
      b.resource = ctx.param_string(dep.param);
      ctx.dependencies.push_back(std::move(b));
    }
    rt->bind_dependencies(ctx);
    for (const auto& b : ctx.dependencies)
      if (b.instance == nullptr)
        return Status::error("parameter '" + b.param + "' names '" + b.resource +
                             "', which is not an open resource of the pipeline")
            .with_prefix(prefix);
    Result<std::unique_ptr<Resource>> made = Status::error("factory failed");
    try {
      made = rs.entry->factory(ctx);
    } catch (const std::exception& e) {
      made = Status::error(std::string("factory threw: ") + e.what());
    } catch (...) {
      made = Status::error("factory threw an unknown exception");
    }
    if (!made.ok()) return made.status().with_prefix(prefix);
    if (!made.value()) return Status::error("factory returned null").with_prefix(prefix);
    Status st;
    try {
      st = made.value()->open(ctx);
    } catch (const std::exception& e) {
      st = Status::error(std::string("open threw: ") + e.what());
    }
    const size_t i = static_cast<size_t>(ri);
    rt->resources_[i] = std::move(made.value());
    rt->resource_contexts_[i] = std::move(ctx);
    rt->resource_entries_[i] = rs.entry;
    rt->resource_open_[i] = st.ok();
    rt->open_order_.push_back(ri);
    if (!st.ok()) return st.with_prefix(prefix);
    // Dependents rely on the declared capabilities; a contract that promises one the instance
    // does not answer is a bug of the resource, caught here rather than in a dependent.
    for (const auto& id : rs.entry->contract.provides)
      if (rt->resources_[i]->find_interface(id) == nullptr)
        return Status::error("the contract declares capability '" + id +
                             "' but find_interface does not provide it after open")
            .with_prefix(prefix);
  }
  std::vector<Resource*> raw;
  for (auto& r : rt->resources_) raw.push_back(r.get());
  if (options.executor == ExecutorKind::kTbb) rt->arena_ = make_tbb_arena(rt->threads_);
  for (size_t g = 0; g < p.graphs.size(); ++g) {
    auto gi = std::make_unique<GraphInstance>(p.graphs[g], static_cast<int>(g));
    TickInfo open_tick{p.seed, 0, 0, 0, p.graphs[g].name};
    MF_RETURN_IF_ERROR(gi->open(raw, p.resources, open_tick));
    if (rt->arena_)
      rt->executors_.push_back(make_tbb_executor(*gi, rt->arena_, rt->trace_.get()));
    else
      rt->executors_.push_back(make_serial_executor(*gi, rt->trace_.get()));
    rt->graphs_.push_back(std::move(gi));
  }
  return rt;
}

Runtime::~Runtime() {
  executors_.clear();
  for (auto& g : graphs_) (void)g->close();
  graphs_.clear();
  // Dependents close before the resources they depend on.
  for (auto it = open_order_.rbegin(); it != open_order_.rend(); ++it) {
    const size_t i = static_cast<size_t>(*it);
    if (resource_open_[i] && resources_[i]) (void)resources_[i]->close();
  }
  resources_.clear();
  arena_.reset();
}

Status Runtime::run_graph(int g, int64_t episode, int64_t step) {
  if (g < 0 || static_cast<size_t>(g) >= graphs_.size())
    return Status::error("no graph with index " + std::to_string(g));
  TickInfo t{pipeline_->seed, episode, step, tick_, pipeline_->graphs[static_cast<size_t>(g)].name};
  ++tick_;
  return executors_[static_cast<size_t>(g)]->run(t);
}

Status Runtime::run_graph(const std::string& name, int64_t episode, int64_t step) {
  int g = pipeline_->graph_index(name);
  if (g < 0) return Status::error("no graph named '" + name + "'");
  return run_graph(g, episode, step);
}

Status Runtime::run_ticks(const std::string& name, int64_t n, int64_t episode) {
  int g = pipeline_->graph_index(name);
  if (g < 0) return Status::error("no graph named '" + name + "'");
  for (int64_t s = 0; s < n; ++s) MF_RETURN_IF_ERROR(run_graph(g, episode, s));
  return Status();
}

Status Runtime::run_episode(int64_t ep, const TickHook& after_tick) {
  const PipelineSchedule& s = pipeline_->schedule;
  auto tick = [&](int g, int64_t r) {
    MF_RETURN_IF_ERROR(run_graph(g, ep, r));
    return after_tick ? after_tick(g, r) : Status();
  };
  for (const auto& e : s.episode)
    for (int64_t r = 0; r < e.repeat; ++r) MF_RETURN_IF_ERROR(tick(e.graph, r));
  for (const auto& every : s.every) {
    if ((ep + 1) % every.episodes != 0) continue;
    for (const auto& e : every.run)
      for (int64_t r = 0; r < e.repeat; ++r) MF_RETURN_IF_ERROR(tick(e.graph, r));
  }
  return Status();
}

Status Runtime::run_schedule(const std::function<Status(int64_t)>& after_episode) {
  const PipelineSchedule& s = pipeline_->schedule;
  for (int64_t ep = 0; ep < s.episodes; ++ep) {
    MF_RETURN_IF_ERROR(run_episode(ep));
    if (after_episode) MF_RETURN_IF_ERROR(after_episode(ep));
  }
  return Status();
}

Result<SwapReport> Runtime::swap_with(const SwapFn& swap) {
  // Lend every live slot to the swap, then take them back: each slot then holds either the old
  // instance (nothing matched, or the swap failed and rolled back) or its replacement.
  std::vector<ResourceSlot> rslots(resources_.size());
  for (size_t i = 0; i < resources_.size(); ++i) {
    rslots[i].context = resource_contexts_[i];
    // A replacement opens against the dependencies live now (an earlier swap may have replaced
    // them since this resource was opened); bound before any slot is lent out below.
    bind_dependencies(rslots[i].context);
  }
  for (size_t i = 0; i < resources_.size(); ++i) {
    rslots[i].entry = resource_entries_[i];
    rslots[i].resource = std::move(resources_[i]);
  }
  std::vector<std::vector<NodeSlot>> nslots(graphs_.size());
  SwapTarget target;
  for (auto& r : rslots) target.resources.push_back(&r);
  for (size_t g = 0; g < graphs_.size(); ++g) {
    GraphInstance& gi = *graphs_[g];
    nslots[g].resize(gi.size());
    for (size_t n = 0; n < gi.size(); ++n) {
      NodeSlot& slot = nslots[g][n];
      slot.binding = &gi.binding(static_cast<int>(n));
      slot.entry = gi.entry_slot(static_cast<int>(n));
      slot.op = std::move(gi.op_slot(static_cast<int>(n)));
      target.nodes.push_back(&slot);
    }
  }
  TickInfo tick{pipeline_->seed, 0, 0, tick_, "hot_swap"};
  Result<SwapReport> report = Status::error("swap function threw");
  try {
    report = swap(target, tick);
  } catch (const std::exception& e) {
    report = Status::error(std::string("swap threw: ") + e.what());
  }
  for (size_t i = 0; i < resources_.size(); ++i) {
    resources_[i] = std::move(rslots[i].resource);
    resource_entries_[i] = rslots[i].entry;
  }
  for (size_t g = 0; g < graphs_.size(); ++g) {
    GraphInstance& gi = *graphs_[g];
    for (size_t n = 0; n < gi.size(); ++n) {
      gi.op_slot(static_cast<int>(n)) = std::move(nslots[g][n].op);
      gi.entry_slot(static_cast<int>(n)) = nslots[g][n].entry;
    }
  }
  return report;
}

Result<SwapReport> Runtime::hot_swap(const NameMap& map, const Registry& registry) {
  return swap_with([&](SwapTarget& target, const TickInfo& tick) {
    return swap_nodes(target, map, registry_operator_lookup(registry),
                      registry_resource_lookup(registry), tick);
  });
}

void Runtime::bind_dependencies(ResourceContext& ctx) const {
  for (auto& b : ctx.dependencies) {
    const int i = pipeline_->resource_index(b.resource);
    b.instance = i >= 0 && resource_open_[static_cast<size_t>(i)]
                     ? resources_[static_cast<size_t>(i)].get()
                     : nullptr;
  }
}

Resource* Runtime::resource(const std::string& name) const {
  int i = pipeline_->resource_index(name);
  return i < 0 ? nullptr : resources_[static_cast<size_t>(i)].get();
}

const Value* Runtime::output(const std::string& graph_name, const std::string& node,
                             const std::string& port) const {
  int g = pipeline_->graph_index(graph_name);
  if (g < 0) return nullptr;
  const GraphSpec& gs = pipeline_->graphs[static_cast<size_t>(g)];
  int n = gs.node_index(node);
  if (n < 0) return nullptr;
  int o = gs.nodes[static_cast<size_t>(n)].contract().output_index(port);
  if (o < 0) return nullptr;
  return &graphs_[static_cast<size_t>(g)]->outputs(n)[static_cast<size_t>(o)];
}

Status Runtime::save_state(StateDict& out) const {
  for (size_t i = 0; i < resources_.size(); ++i) {
    StateDict d;
    MF_RETURN_IF_ERROR(resources_[i]->save_state(d).with_prefix(
        "resource '" + pipeline_->resources[i].name + "'"));
    out.merge_prefixed("resources." + pipeline_->resources[i].name, std::move(d));
  }
  for (size_t g = 0; g < graphs_.size(); ++g) {
    const GraphSpec& gs = pipeline_->graphs[g];
    for (size_t n = 0; n < gs.nodes.size(); ++n) {
      StateDict d;
      MF_RETURN_IF_ERROR(graphs_[g]
                             ->op(static_cast<int>(n))
                             ->save_state(d)
                             .with_prefix("node '" + gs.nodes[n].id + "'"));
      out.merge_prefixed("nodes." + gs.name + "." + gs.nodes[n].id, std::move(d));
    }
  }
  return Status();
}

Status Runtime::load_state(const StateDict& in) {
  for (size_t i = 0; i < resources_.size(); ++i) {
    StateDict d = in.sub("resources." + pipeline_->resources[i].name);
    MF_RETURN_IF_ERROR(resources_[i]->load_state(d).with_prefix(
        "resource '" + pipeline_->resources[i].name + "'"));
  }
  for (size_t g = 0; g < graphs_.size(); ++g) {
    const GraphSpec& gs = pipeline_->graphs[g];
    for (size_t n = 0; n < gs.nodes.size(); ++n) {
      StateDict d = in.sub("nodes." + gs.name + "." + gs.nodes[n].id);
      MF_RETURN_IF_ERROR(graphs_[g]
                             ->op(static_cast<int>(n))
                             ->load_state(d)
                             .with_prefix("node '" + gs.nodes[n].id + "'"));
    }
  }
  return Status();
}

nlohmann::json Runtime::stats_json() const {
  nlohmann::json rows = nlohmann::json::array();
  for (size_t g = 0; g < graphs_.size(); ++g) {
    const GraphSpec& gs = pipeline_->graphs[g];
    for (int n : gs.topo) {
      const NodeStats& s = graphs_[g]->stats(n);
      rows.push_back(
          {{"graph", gs.name},
           {"node", gs.nodes[static_cast<size_t>(n)].id},
           {"op", gs.nodes[static_cast<size_t>(n)].op},
           {"calls", s.calls},
           {"total_ms", static_cast<double>(s.total_ns) / 1e6},
           {"mean_us",
            s.calls ? static_cast<double>(s.total_ns) / 1e3 / static_cast<double>(s.calls) : 0.0}});
    }
  }
  return rows;
}

void Runtime::print_stats(std::ostream& os) const {
  char line[256];
  std::snprintf(line, sizeof line, "%-12s %-16s %-22s %10s %12s %12s\n", "graph", "node", "op",
                "calls", "total_ms", "mean_us");
  os << line;
  for (const auto& r : stats_json()) {
    std::snprintf(line, sizeof line, "%-12s %-16s %-22s %10lld %12.3f %12.3f\n",
                  r["graph"].get<std::string>().c_str(), r["node"].get<std::string>().c_str(),
                  r["op"].get<std::string>().c_str(),
                  static_cast<long long>(r["calls"].get<int64_t>()), r["total_ms"].get<double>(),
                  r["mean_us"].get<double>());
    os << line;
  }
}

void Runtime::clear_stats() {
  for (auto& g : graphs_) g->clear_stats();
}

nlohmann::json Runtime::trace_json() const {
  if (!trace_) return nlohmann::json{{"traceEvents", nlohmann::json::array()}};
  std::vector<std::string> gnames;
  std::vector<std::vector<std::string>> nnames, nops;
  for (const auto& g : pipeline_->graphs) {
    gnames.push_back(g.name);
    nnames.emplace_back();
    nops.emplace_back();
    for (const auto& n : g.nodes) {
      nnames.back().push_back(n.id);
      nops.back().push_back(n.op);
    }
  }
  return trace_->to_chrome_json(gnames, nnames, nops);
}

Status Runtime::write_trace(const std::string& path) const {
  std::ofstream f(path);
  if (!f) return Status::error("cannot write trace file '" + path + "'");
  f << trace_json().dump() << "\n";
  return f ? Status() : Status::error("failed writing trace file '" + path + "'");
}

}  // namespace mf
