// The memory estimate: what the graphs' tensors will take once the runtime opens, computed from
// the static shapes validation already knows, so that a pipeline too large for the machine is
// refused with its causes instead of failing (or being killed) after a run directory was made.
// Resource-internal state (env state, buffers, networks) is not counted: the estimate is a
// lower bound, and the outputs that carry env x agent rows are what grows with a pipeline.
#include <algorithm>
#include <cstdio>
#include <limits>

#include "graph/json_util.h"
#include "graph/validate/context.h"

namespace mf::validate {

namespace {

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

struct Item {
  int64_t bytes = 0;
  std::string what;
  const NodeSpec* node = nullptr;
};

}  // namespace

void memory(Context& cx, const Pipeline& p) {
  if (!cx.options.max_memory) return;
  std::vector<Item> items;
  int64_t total = 0;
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
        const Shape& s = ns.out_shapes[o];
        int64_t bytes = 0;
        // Shapes are checked to fit in 2^63 bytes (edges.cc); their sum may still not.
        if (__builtin_mul_overflow(*s.checked_numel() * 4, copies, &bytes) ||
            __builtin_add_overflow(total, bytes, &total))
          total = std::numeric_limits<int64_t>::max();
        std::string symbols;
        for (const auto& [sym, v] : ns.symbols.entries())
          symbols += (symbols.empty() ? "" : ", ") + sym + " = " + std::to_string(v);
        items.push_back({bytes,
                         "graph '" + g.name + "' node '" + ns.id + "' output '" +
                             ns.contract().outputs[o].name + "' " + s.to_string() +
                             (symbols.empty() ? "" : " (" + symbols + ")"),
                         &ns});
      }
    }
  }
  if (total <= *cx.options.max_memory) return;
  std::stable_sort(items.begin(), items.end(),
                   [](const Item& a, const Item& b) { return a.bytes > b.bytes; });
  std::string largest;
  for (size_t i = 0; i < items.size() && i < 3; ++i)
    largest += (i ? "; " : "") + items[i].what + ": " + bytes_text(items[i].bytes);
  // At the largest output's node: its parameters, or those of the resource it is sized by, are
  // the ones to lower.
  const NodeSpec& top = *items.front().node;
  cx.add(top.pointer,
         "the pipeline's tensors need an estimated " + bytes_text(total) +
             ", more than the memory limit of " + bytes_text(*cx.options.max_memory) +
             " (--max-memory; default: the machine's available memory); the largest: " + largest,
         "at most " + bytes_text(*cx.options.max_memory), bytes_text(total), top.id);
}

}  // namespace mf::validate
