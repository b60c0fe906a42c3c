#include "graph/trace.h"

#include <algorithm>

namespace mf {

TraceRecorder::TraceRecorder(int thread_slots)
    : origin_(std::chrono::steady_clock::now()),
      slots_(static_cast<size_t>(std::max(1, thread_slots))) {}

void TraceRecorder::reserve(size_t n) {
  for (auto& s : slots_) s.reserve(n);
}

void TraceRecorder::record(const TraceEvent& e) {
  size_t slot =
      e.tid >= 0 && static_cast<size_t>(e.tid) < slots_.size() ? static_cast<size_t>(e.tid) : 0;
  slots_[slot].push_back(e);
}

size_t TraceRecorder::size() const {
  size_t n = 0;
  for (const auto& s : slots_) n += s.size();
  return n;
}

std::vector<TraceEvent> TraceRecorder::events() const {
  std::vector<TraceEvent> all;
  for (const auto& s : slots_) all.insert(all.end(), s.begin(), s.end());
  std::sort(all.begin(), all.end(),
            [](const TraceEvent& a, const TraceEvent& b) { return a.start_ns < b.start_ns; });
  return all;
}

nlohmann::json TraceRecorder::to_chrome_json(
    const std::vector<std::string>& graph_names,
    const std::vector<std::vector<std::string>>& node_names,
    const std::vector<std::vector<std::string>>& node_ops) const {
  using nlohmann::json;
  json evs = json::array();
  std::vector<int> tids;
  for (const auto& e : events()) {
    const size_t g = static_cast<size_t>(e.graph), n = static_cast<size_t>(e.node);
    json ev;
    ev["name"] = g < node_names.size() && n < node_names[g].size() ? node_names[g][n] : "?";
    ev["cat"] = g < node_ops.size() && n < node_ops[g].size() ? node_ops[g][n] : "?";
    ev["ph"] = "X";
    ev["ts"] = static_cast<double>(e.start_ns) / 1000.0;
    ev["dur"] = static_cast<double>(e.dur_ns) / 1000.0;
    ev["pid"] = 1;
    ev["tid"] = e.tid;
    ev["args"] = {{"graph", g < graph_names.size() ? graph_names[g] : "?"}, {"tick", e.tick}};
    evs.push_back(std::move(ev));
    if (std::find(tids.begin(), tids.end(), e.tid) == tids.end()) tids.push_back(e.tid);
  }
  for (int t : tids) {
    evs.push_back({{"name", "thread_name"},
                   {"ph", "M"},
                   {"pid", 1},
                   {"tid", t},
                   {"args", {{"name", "worker " + std::to_string(t)}}}});
  }
  return json{{"traceEvents", evs}, {"displayTimeUnit", "ns"}};
}

}  // namespace mf
