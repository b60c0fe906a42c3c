#include "operators/gacrl/radius_graph.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace mf::gacrl {
namespace {

// Env 0: agents 0 and 1 at distance 1.0, agent 2 far away (isolated). Env 1: agents at distance
// exactly 1.5 (not an edge: strictly closer than the radius) and 1.49 (an edge).
std::vector<float> two_envs() {
  return {0.0f, 0.0f, 1.0f, 0.0f, 5.0f, 5.0f,    // env 0
          0.0f, 0.0f, 1.5f, 0.0f, 0.0f, 1.49f};  // env 1
}

TEST(RadiusGraph, EdgesAreTheCloserPairsBothWaysInReceiverOrder) {
  RadiusGraph g;
  const auto p = two_envs();
  g.build(p.data(), 2, 3, 1.5f);
  // env 0: 0<-1, 1<-0; env 1: 3<-5, 5<-3 (rows 3 and 4 are 1.5 apart; 4 and 5: sqrt(1.5^2+1.49^2)).
  EXPECT_EQ(g.receiver(), (std::vector<int32_t>{0, 1, 3, 5}));
  EXPECT_EQ(g.sender(), (std::vector<int32_t>{1, 0, 5, 3}));
  ASSERT_EQ(g.offset().size(), 8u);
  EXPECT_FLOAT_EQ(g.offset()[0], 1.0f);  // p_1 - p_0
  EXPECT_FLOAT_EQ(g.offset()[1], 0.0f);
  EXPECT_FLOAT_EQ(g.offset()[2], -1.0f);  // p_0 - p_1
  EXPECT_FLOAT_EQ(g.offset()[5], 1.49f);  // p_5 - p_3, y
  EXPECT_EQ(g.degree(2), 0);              // isolated
  EXPECT_EQ(g.degree(4), 0);              // exactly at the radius: no edge
  std::vector<float> adj(2 * 3 * 3);
  g.adjacency(adj.data());
  EXPECT_EQ(adj[0 * 3 + 1], 1.0f);      // env 0: 0 <- 1
  EXPECT_EQ(adj[1 * 3 + 0], 1.0f);      // env 0: 1 <- 0
  EXPECT_EQ(adj[9 + 0 * 3 + 2], 1.0f);  // env 1: 0 <- 2
  EXPECT_EQ(adj[9 + 0 * 3 + 1], 0.0f);  // env 1: 0 and 1 at 1.5
  int ones = 0;
  for (float a : adj) ones += a == 1.0f;
  EXPECT_EQ(ones, 4);
}

TEST(RadiusGraph, OneAgentHasNoEdgesAndAggregatesToZero) {
  RadiusGraph g;
  const std::vector<float> p = {0.0f, 0.0f, 0.3f, 0.1f};  // 2 envs of 1 agent
  g.build(p.data(), 2, 1, 1.5f);
  EXPECT_EQ(g.edges(), 0);
  nn::Tape<float> tape;
  nn::Mat<float> f(2, 3);
  f.setConstant(2.0f);
  const auto out = tape.value(aggregate_neighbours(tape, tape.input(f), g, Aggregate::kMean));
  ASSERT_EQ(out.rows(), 2);
  ASSERT_EQ(out.cols(), 5);
  for (int k = 0; k < out.size(); ++k) EXPECT_EQ(out.data()[k], 0.0f);
}

TEST(RadiusGraph, AggregatesSendersFeaturesAndOffsets) {
  RadiusGraph g;
  const std::vector<float> p = {0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 1.0f, 9.0f, 9.0f};  // 1 env, N = 4
  g.build(p.data(), 1, 4, 1.5f);
  nn::Mat<double> f(4, 1);
  f << 1.0, 10.0, 100.0, 1000.0;
  for (Aggregate kind : {Aggregate::kSum, Aggregate::kMean}) {
    nn::Tape<double> tape;
    const auto out = tape.value(aggregate_neighbours(tape, tape.input(f), g, kind));
    const double div = kind == Aggregate::kMean ? 2.0 : 1.0;
    // Agent 0 hears 1 and 2: features 10 + 100, offsets (1, 0) + (0, 1).
    EXPECT_DOUBLE_EQ(out(0, 0), 110.0 / div);
    EXPECT_DOUBLE_EQ(out(0, 1), 1.0 / div);
    EXPECT_DOUBLE_EQ(out(0, 2), 1.0 / div);
    // Agent 1 hears 0 and 2 (distance sqrt 2 < 1.5): 1 + 100; offsets (-1, 0) + (-1, 1).
    EXPECT_DOUBLE_EQ(out(1, 0), 101.0 / div);
    EXPECT_NEAR(out(1, 1), -2.0 / div, 1e-7);
    // Agent 3 is isolated: zero.
    for (int c = 0; c < 3; ++c) EXPECT_EQ(out(3, c), 0.0);
  }
}

// Relabelling the agents of an env relabels the aggregates the same way.
TEST(RadiusGraph, AggregationIsInvariantToPermutingAgents) {
  const int N = 6;
  std::vector<float> p(2 * N);
  nn::Mat<float> f(N, 4);
  for (int i = 0; i < N; ++i) {
    p[2 * i] = std::sin(1.7f * i) * 1.2f;
    p[2 * i + 1] = std::cos(0.9f * i) * 1.1f;
    for (int c = 0; c < 4; ++c) f(i, c) = 0.25f * i - 0.5f * c + 0.125f * i * c;
  }
  const int perm[N] = {3, 0, 5, 1, 4, 2};  // new agent k is old agent perm[k]
  std::vector<float> pp(2 * N);
  nn::Mat<float> fp(N, 4);
  for (int k = 0; k < N; ++k) {
    pp[2 * k] = p[2 * perm[k]];
    pp[2 * k + 1] = p[2 * perm[k] + 1];
    fp.row(k) = f.row(perm[k]);
  }
  for (Aggregate kind : {Aggregate::kSum, Aggregate::kMean}) {
    RadiusGraph g, gp;
    g.build(p.data(), 1, N, 1.5f);
    gp.build(pp.data(), 1, N, 1.5f);
    EXPECT_EQ(g.edges(), gp.edges());
    EXPECT_GT(g.edges(), 4);
    nn::Tape<float> t1, t2;
    const auto a = t1.value(aggregate_neighbours(t1, t1.input(f), g, kind));
    const auto b = t2.value(aggregate_neighbours(t2, t2.input(fp), gp, kind));
    for (int k = 0; k < N; ++k)
      for (int c = 0; c < a.cols(); ++c) EXPECT_NEAR(b(k, c), a(perm[k], c), 1e-5) << k << "," << c;
  }
}

// Gradients reach exactly the senders: d sum(out * w) / d f_j = sum over j's edges of w_receiver.
TEST(RadiusGraph, GradientsFlowToTheSenders) {
  RadiusGraph g;
  const auto p = two_envs();
  g.build(p.data(), 2, 3, 1.5f);
  nn::Mat<double> f(6, 2), w(6, 4);
  for (int k = 0; k < 12; ++k) f.data()[k] = 0.1 * k;
  for (int k = 0; k < 24; ++k) w.data()[k] = 1.0 + k;
  nn::Tape<double> tape;
  const nn::Var x = tape.leaf(f);
  const nn::Var out = aggregate_neighbours(tape, x, g, Aggregate::kSum);
  tape.backward(tape.sum(tape.mul(out, tape.input(w))));
  const auto grad = tape.grad(x);
  // Row 1 sends only to row 0; row 0 only to row 1; rows 2 and 4 send nothing; 5 -> 3, 3 -> 5.
  EXPECT_DOUBLE_EQ(grad(1, 0), w(0, 0));
  EXPECT_DOUBLE_EQ(grad(0, 1), w(1, 1));
  EXPECT_DOUBLE_EQ(grad(5, 0), w(3, 0));
  EXPECT_DOUBLE_EQ(grad(3, 1), w(5, 1));
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(grad(2, c), 0.0);
    EXPECT_EQ(grad(4, c), 0.0);
  }
}

TEST(RadiusGraph, RebuildingKeepsItsMemory) {
  RadiusGraph g;
  std::vector<float> p = {0.0f, 0.0f, 0.1f, 0.0f, 0.2f, 0.0f};  // all within range
  g.build(p.data(), 1, 3, 1.5f);
  EXPECT_EQ(g.edges(), 6);
  const int32_t* before = g.receiver().data();
  p = {0.0f, 0.0f, 3.0f, 0.0f, 6.0f, 0.0f};  // none
  g.build(p.data(), 1, 3, 1.5f);
  EXPECT_EQ(g.edges(), 0);
  p = {0.0f, 0.0f, 0.1f, 0.0f, 0.2f, 0.0f};
  g.build(p.data(), 1, 3, 1.5f);
  EXPECT_EQ(g.receiver().data(), before);  // same storage: reserved for the densest graph
}

}  // namespace
}  // namespace mf::gacrl
