#include "tools/train/update_log.h"

#include <algorithm>
#include <set>

namespace mf::train {

namespace {

// The metrics record at (graph, node, port) of the session's runtime.
const MetricRecord& record_at(const TrainSession& session, int graph, int node, int port) {
  return session.runtime().graph(graph).outputs(node)[static_cast<size_t>(port)].metrics;
}

}  // namespace

UpdateLog::UpdateLog(const TrainSession& session) {
  const Pipeline& p = session.pipeline();
  every_episode_.assign(p.graphs.size(), 0);
  every_k_.resize(p.graphs.size());
  for (const auto& e : p.schedule.episode)
    if (e.graph >= 0 && e.repeat >= 1) every_episode_[static_cast<size_t>(e.graph)] = 1;
  for (const auto& every : p.schedule.every)
    for (const auto& e : every.run)
      if (e.graph >= 0 && e.repeat >= 1)
        every_k_[static_cast<size_t>(e.graph)].push_back(every.episodes);
  std::set<std::string> taken;
  for (size_t g = 0; g < p.graphs.size(); ++g) {
    if (!session.update_graph(static_cast<int>(g))) continue;
    const GraphSpec& spec = p.graphs[g];
    for (size_t n = 0; n < spec.nodes.size(); ++n) {
      const std::vector<PortSpec>& outs = spec.nodes[n].contract().outputs;
      const auto metrics_ports = std::count_if(
          outs.begin(), outs.end(), [](const PortSpec& o) { return o.type_key == kTypeMetrics; });
      for (size_t o = 0; o < outs.size(); ++o) {
        if (outs[o].type_key != kTypeMetrics) continue;
        const MetricRecord& r =
            record_at(session, static_cast<int>(g), static_cast<int>(n), static_cast<int>(o));
        for (size_t i = 0; i < r.size(); ++i) {
          const std::string& field = r.entries()[i].first;
          std::string name = spec.nodes[n].id + "." +
                             (metrics_ports > 1 ? outs[o].name + "." : std::string()) + field;
          if (taken.count(name)) name = spec.name + "." + name;
          taken.insert(name);
          columns_.push_back(name);
          fields_.push_back(Field{static_cast<int>(g), static_cast<int>(n), static_cast<int>(o),
                                  field, static_cast<int>(i)});
        }
      }
    }
  }
}

bool UpdateLog::runs(int graph, int64_t episode) const {
  if (every_episode_[static_cast<size_t>(graph)]) return true;
  for (int64_t k : every_k_[static_cast<size_t>(graph)])
    if ((episode + 1) % k == 0) return true;
  return false;
}

bool UpdateLog::has_row(int64_t episode) const {
  for (const Field& f : fields_)
    if (runs(f.graph, episode)) return true;
  return false;
}

void UpdateLog::rebind(const TrainSession& session) {
  for (Field& f : fields_) f.index = record_at(session, f.graph, f.node, f.port).index_of(f.field);
}

void UpdateLog::read(const TrainSession& session, int64_t episode, std::vector<double>& values,
                     std::vector<uint8_t>& present) const {
  values.assign(fields_.size(), 0.0);
  present.assign(fields_.size(), 0);
  for (size_t c = 0; c < fields_.size(); ++c) {
    const Field& f = fields_[c];
    if (f.index < 0 || !runs(f.graph, episode)) continue;
    const MetricRecord& r = record_at(session, f.graph, f.node, f.port);
    if (static_cast<size_t>(f.index) >= r.size()) continue;
    values[c] = r.get(f.index);
    present[c] = 1;
  }
}

}  // namespace mf::train
