// The memory estimate: what the graphs' tensors and the resources will take once the runtime
// opens, computed from the static shapes validation already knows and from each resource
// contract's `memory` (env state, rollout and replay buffers), so that a pipeline too large for
// the machine is refused with its causes instead of failing (or being killed) after a run
// directory was made. Networks count their parameters, gradients, optimiser state and target
// copies (kit::network_memory), and training the state a checkpoint copies out of the resources
// (MemoryPart::saved: held once while a checkpoint is written or read). Not counted:
// training tapes and operator workspaces (docs/plugins.md measures the gap). The evaluation
// runtime, which lives beside the trained one during the final evaluation, is added by
// train::check_evaluation (tools/train/evaluation_pipeline.cc).
#include <algorithm>
#include <cstdio>
#include <limits>
#include <optional>

#include "graph/json_util.h"
#include "graph/resource.h"
#include "graph/validate/context.h"

namespace mf {

std::string bytes_text(int64_t bytes) {
  const char* units[] = {"bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
  double v = static_cast<double>(bytes);
  size_t u = 0;
  while (v >= 1024.0 && u + 1 < std::size(units)) {
    v /= 1024.0;
    ++u;
  }
  char buf[64];
  std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.1f %s", v, units[u]);
  return buf;
}

namespace {

// The EnvShape of the env that resource `r` depends on, when its contract can give it from its
// parameters; nullopt otherwise.
std::optional<EnvShape> env_of(const Pipeline& p, const ResourceSpec& r) {
  for (const ResourceDependency& d : r.entry->contract.dependencies) {
    if (d.capability != EnvShape::kInterfaceId) continue;
    const auto it = r.params.find(d.param);
    if (it == r.params.end() || !it->is_string()) return std::nullopt;
    for (const ResourceSpec& env : p.resources) {
      if (env.name != it->get<std::string>() || !env.entry || !env.entry->contract.static_env_shape)
        continue;
      auto shape = env.entry->contract.static_env_shape(env.params);
      if (shape.ok()) return shape.value();
    }
    return std::nullopt;
  }
  return std::nullopt;
}

}  // namespace

MemoryEstimate estimate_memory(const Pipeline& p, MemoryUse use) {
  MemoryEstimate est;
  for (const GraphSpec& g : p.graphs) {
    for (size_t n = 0; n < g.nodes.size(); ++n) {
      const NodeSpec& ns = g.nodes[n];
      if (!ns.entry) continue;
      for (size_t o = 0; o < ns.out_known.size(); ++o) {
        if (!ns.out_known[o]) continue;
        // A delayed input keeps its own copy of the value (executor.cc, delay buffers).
        int64_t copies = 1;
        for (const NodeSpec& reader : g.nodes)
          for (const InputSource& in : reader.inputs)
            if (in.delayed && in.node == static_cast<int>(n) && in.port == static_cast<int>(o))
              ++copies;
        // Shapes are checked to fit in 2^63 bytes (edges.cc); with their copies and summed
        // they may still not.
        const Shape& s = ns.out_shapes[o];
        const int64_t bytes = saturating_product({*s.checked_numel(), 4, copies});
        est.total = saturating_sum(est.total, bytes);
        std::string symbols;
        for (const auto& [sym, v] : ns.symbols.entries())
          symbols += (symbols.empty() ? "" : ", ") + sym + " = " + std::to_string(v);
        est.items.push_back({bytes,
                             "graph '" + g.name + "' node '" + ns.id + "' output '" +
                                 ns.contract().outputs[o].name + "' " + s.to_string() +
                                 (symbols.empty() ? "" : " (" + symbols + ")"),
                             ns.pointer, ns.id});
      }
    }
  }
  int64_t saved = 0, most_saved = 0;
  std::string most_saved_pointer;  // of the resource saving the most: where to lower the state
  for (const ResourceSpec& r : p.resources) {
    if (!r.entry || !r.entry->contract.memory) continue;
    const std::optional<EnvShape> env = env_of(p, r);
    ResourceSizing sizing;
    sizing.params = &r.params;
    sizing.env = env ? &*env : nullptr;
    int64_t saved_here = 0;
    for (MemoryPart& part : r.entry->contract.memory(sizing)) {
      if (use == MemoryUse::kEvaluate && part.on_first_write) continue;
      est.total = saturating_sum(est.total, part.bytes);
      est.items.push_back({part.bytes, "resource '" + r.name + "' " + part.what, r.pointer, ""});
      saved_here = saturating_sum(saved_here, part.saved);
    }
    saved = saturating_sum(saved, saved_here);
    est.saved = saved;
    if (saved_here > most_saved) {
      most_saved = saved_here;
      most_saved_pointer = r.pointer;
    }
  }
  if (use == MemoryUse::kTrain && saved > 0) {
    est.total = saturating_sum(est.total, saved);
    est.items.push_back({saved,
                         "checkpoint state (a copy of what the resources save, held while a "
                         "checkpoint is written or read)",
                         most_saved_pointer, ""});
  }
  std::stable_sort(est.items.begin(), est.items.end(),
                   [](const MemoryItem& a, const MemoryItem& b) { return a.bytes > b.bytes; });
  return est;
}

std::string MemoryEstimate::largest(size_t k) const {
  std::string text;
  for (size_t i = 0; i < items.size() && i < k; ++i)
    text += (i ? "; " : "") + items[i].what + ": " + bytes_text(items[i].bytes);
  return text;
}

namespace validate {

void memory(Context& cx, const Pipeline& p) {
  if (!cx.options.max_memory) return;
  const MemoryEstimate est = estimate_memory(p);
  if (est.total <= *cx.options.max_memory || est.items.empty()) return;
  // At the largest item: its node's parameters (or those of the resource it is sized by), or
  // the resource's, are the ones to lower.
  const MemoryItem& top = est.items.front();
  cx.add(top.pointer,
         "the pipeline's tensors and resources need an estimated " + bytes_text(est.total) +
             ", more than the memory limit of " + bytes_text(*cx.options.max_memory) +
             " (--max-memory; default: the machine's available memory); the largest: " +
             est.largest(3),
         "at most " + bytes_text(*cx.options.max_memory), bytes_text(est.total), top.node);
}

}  // namespace validate
}  // namespace mf
