// Per-node timing: always-on call counts and total time, and an optional Chrome trace
// (one complete "X" slice per node run, tid = executor thread slot) that Perfetto opens.
#pragma once

#include <chrono>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "base/status.h"

namespace mf {

struct NodeStats {
  int64_t calls = 0;
  int64_t total_ns = 0;
};

struct TraceEvent {
  int32_t graph = 0;
  int32_t node = 0;
  int32_t tid = 0;
  int64_t tick = 0;
  int64_t start_ns = 0;  // since the recorder's origin
  int64_t dur_ns = 0;
};

// Collects node-run slices. Each executor thread slot appends to its own buffer, so recording
// takes no lock; call reserve() up front to avoid growth on the hot path.
class TraceRecorder {
 public:
  explicit TraceRecorder(int thread_slots = 8);
  void reserve(size_t events_per_slot);
  int64_t now_ns() const {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() -
                                                                origin_)
        .count();
  }
  void record(const TraceEvent& e);
  size_t size() const;
  std::vector<TraceEvent> events() const;  // all slots, sorted by start
  // names[graph] = graph name, node_names[graph][node] = node id, node_ops likewise.
  nlohmann::json to_chrome_json(const std::vector<std::string>& graph_names,
                                const std::vector<std::vector<std::string>>& node_names,
                                const std::vector<std::vector<std::string>>& node_ops) const;

 private:
  std::chrono::steady_clock::time_point origin_;
  std::vector<std::vector<TraceEvent>> slots_;
};

}  // namespace mf
