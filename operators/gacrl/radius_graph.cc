#include "operators/gacrl/radius_graph.h"

#include <algorithm>
#include <span>
#include <type_traits>

namespace mf::gacrl {

void RadiusGraph::build(const float* positions, int envs, int agents, float radius) {
  envs_ = envs;
  agents_ = agents;
  receiver_.clear();
  sender_.clear();
  offset_.clear();
  degree_.assign(static_cast<size_t>(envs) * agents, 0);
  const size_t most = static_cast<size_t>(envs) * agents * std::max(agents - 1, 0);
  receiver_.reserve(most);  // the densest graph: later builds never allocate
  sender_.reserve(most);
  offset_.reserve(2 * most);
  const float r2 = radius * radius;
  for (int e = 0; e < envs; ++e) {
    for (int i = 0; i < agents; ++i) {
      const int ri = e * agents + i;
      const float xi = positions[2 * ri], yi = positions[2 * ri + 1];
      for (int j = 0; j < agents; ++j) {
        if (j == i) continue;
        const int rj = e * agents + j;
        const float dx = positions[2 * rj] - xi, dy = positions[2 * rj + 1] - yi;
        if (dx * dx + dy * dy >= r2) continue;
        receiver_.push_back(ri);
        sender_.push_back(rj);
        offset_.push_back(dx);
        offset_.push_back(dy);
        ++degree_[static_cast<size_t>(ri)];
      }
    }
  }
}

void RadiusGraph::adjacency(float* out) const {
  const int N = agents_;
  std::fill(out, out + static_cast<size_t>(envs_) * N * N, 0.0f);
  for (size_t k = 0; k < receiver_.size(); ++k) {
    const int e = receiver_[k] / N, i = receiver_[k] % N, j = sender_[k] % N;
    out[(static_cast<size_t>(e) * N + i) * N + j] = 1.0f;
  }
}

template <class T>
nn::Var edge_inputs(nn::Tape<T>& tape, nn::Var features, const RadiusGraph& graph) {
  const auto E = static_cast<int>(graph.edges());
  nn::Var offsets;
  if constexpr (std::is_same_v<T, float>) {
    offsets = tape.view(graph.offset().data(), E, 2);  // in place: no copy per step
  } else {
    nn::Mat<T> off(E, 2);  // double: gradient checks only
    for (int k = 0; k < 2 * E; ++k)
      off.data()[k] = static_cast<T>(graph.offset()[static_cast<size_t>(k)]);
    offsets = tape.input(off);
  }
  return tape.concat_cols(
      {tape.gather_rows(features, std::span<const int32_t>(graph.sender())), offsets});
}

template <class T>
nn::Var aggregate_neighbours(nn::Tape<T>& tape, nn::Var features, const RadiusGraph& graph,
                             Aggregate kind) {
  const nn::Var per_edge = edge_inputs(tape, features, graph);
  const std::span<const int32_t> receivers(graph.receiver());
  return kind == Aggregate::kSum ? tape.segment_sum(per_edge, receivers, graph.rows())
                                 : tape.segment_mean(per_edge, receivers, graph.rows());  // kMean
}

template nn::Var edge_inputs<float>(nn::Tape<float>&, nn::Var, const RadiusGraph&);
template nn::Var edge_inputs<double>(nn::Tape<double>&, nn::Var, const RadiusGraph&);
template nn::Var aggregate_neighbours<float>(nn::Tape<float>&, nn::Var, const RadiusGraph&,
                                             Aggregate);
template nn::Var aggregate_neighbours<double>(nn::Tape<double>&, nn::Var, const RadiusGraph&,
                                              Aggregate);

}  // namespace mf::gacrl
