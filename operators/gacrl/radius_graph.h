// The communication graph of GACRL: in every env, a directed edge j -> i between every pair of
// distinct agents closer than a radius (1.5 by default), rebuilt each step from the positions,
// and the aggregation of the senders' features over it. Edges are an explicit list in (env,
// receiver, sender) order, so the cost of a message pass grows with the edges, and the list is
// what the tape's segment ops reduce over. Allocation-free after the first build at full size.
#pragma once

#include <cstdint>
#include <vector>

#include "operators/nn/tape.h"

namespace mf::gacrl {

class RadiusGraph {
 public:
  // positions [envs * agents, 2] (row e * N + i); an edge j -> i where |p_j - p_i| < radius,
  // i != j, same env.
  void build(const float* positions, int envs, int agents, float radius);

  int envs() const { return envs_; }
  int agents() const { return agents_; }
  int rows() const { return envs_ * agents_; }
  int64_t edges() const { return static_cast<int64_t>(receiver_.size()); }
  // Agent rows of each edge's receiver i and sender j.
  const std::vector<int32_t>& receiver() const { return receiver_; }
  const std::vector<int32_t>& sender() const { return sender_; }
  // [edges, 2]: p_j - p_i, the sender's position relative to the receiver.
  const std::vector<float>& offset() const { return offset_; }
  // Number of senders of each agent row.
  int32_t degree(int row) const { return degree_[static_cast<size_t>(row)]; }
  // [envs, N, N] 0/1 matrix, out[e][i][j] = 1 for an edge j -> i (for recording).
  void adjacency(float* out) const;

 private:
  int envs_ = 0, agents_ = 0;
  std::vector<int32_t> receiver_, sender_, degree_;
  std::vector<float> offset_;
};

// kAttention: a softmax over each receiver's edges of scaled dot products between a query of the
// receiver's features and a key of [sender features, offset] (learned projections, so it is
// built by the policy, which owns them: aggregate_neighbours takes only kSum and kMean).
enum class Aggregate : uint8_t { kSum, kMean, kAttention };

// Per edge (in the graph's order) [features of the sender, offset of the sender]: edges() x
// (features' columns + 2); what aggregate_neighbours reduces and attention weighs.
template <class T>
nn::Var edge_inputs(nn::Tape<T>& tape, nn::Var features, const RadiusGraph& graph);

// For every agent row, the sum (or mean) over its incoming edges of [features of the sender,
// offset of the sender]: rows() x (features' columns + 2). An agent without neighbours gets
// zero. features has rows() rows. Differentiable in features (gather, concat, segment reduce).
template <class T>
nn::Var aggregate_neighbours(nn::Tape<T>& tape, nn::Var features, const RadiusGraph& graph,
                             Aggregate kind);

}  // namespace mf::gacrl
