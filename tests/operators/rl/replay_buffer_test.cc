#include "operators/rl/replay_buffer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

namespace mf::rl {
namespace {

ReplayConfig config(int capacity, int envs) {
  ReplayConfig c;
  c.capacity = capacity;
  c.episode_length = 4;
  c.envs = envs;
  c.agents = 2;
  c.obs_dim = 3;
  return c;
}

// Value encoding (episode id, step, agent, feature) so every read can be checked.
float tag(int id, int t, int i, int d) {
  return static_cast<float>(id * 1000 + t * 100 + i * 10 + d);
}

// Writes and commits E episodes with ids first .. first+E-1.
void write_tagged(ReplayBuffer& b, int first) {
  const ReplayConfig& c = b.config();
  const int E = c.envs, N = c.agents, D = c.obs_dim;
  ASSERT_TRUE(b.begin_episodes().ok());
  std::vector<float> obs(E * N * D), rew(E * N);
  std::vector<int32_t> act(E * N), term(E, 0);
  auto fill_obs = [&](int t) {
    for (int e = 0; e < E; ++e)
      for (int i = 0; i < N; ++i)
        for (int d = 0; d < D; ++d) obs[(e * N + i) * D + d] = tag(first + e, t, i, d);
  };
  for (int t = 0; t < c.episode_length; ++t) {
    fill_obs(t);
    for (int e = 0; e < E; ++e) {
      for (int i = 0; i < N; ++i) {
        act[e * N + i] = (first + e) * 10 + t;
        rew[e * N + i] = -static_cast<float>(first + e) - 0.5f * static_cast<float>(i);
      }
      term[e] = (t == c.episode_length - 1 && (first + e) % 2 == 1) ? 1 : 0;
    }
    ASSERT_TRUE(b.write_step(t, obs.data(), act.data(), rew.data(), term.data()).ok());
  }
  fill_obs(c.episode_length);
  ASSERT_TRUE(b.write_final(obs.data()).ok());
  ASSERT_TRUE(b.commit().ok());
}

// The episode id stored in a slot (read back from its first observation).
int id_of(const ReplayBuffer& b, int64_t slot) {
  return static_cast<int>(b.obs(slot, 0)[0]) / 1000;
}

TEST(ReplayBuffer, ConfigCheckNamesTheProblem) {
  EXPECT_EQ(config(1, 2).check(), "");  // may be loaded and sampled, not written
  EXPECT_NE(config(1, 2).check_writable().find("capacity"), std::string::npos);
  ReplayBuffer small(config(1, 2));
  EXPECT_FALSE(small.begin_episodes().ok());
  EXPECT_FALSE(small.allocated());
  ReplayConfig c = config(8, 2);
  EXPECT_EQ(c.check(), "");
  c.episode_length = 0;
  EXPECT_NE(c.check().find("episode_length"), std::string::npos);
}

TEST(ReplayBuffer, AllocatesOnlyWhenFirstWritten) {
  ReplayBuffer b(config(8, 2));
  EXPECT_FALSE(b.allocated());
  write_tagged(b, 0);
  EXPECT_TRUE(b.allocated());
  EXPECT_EQ(b.size(), 2);
  EXPECT_EQ(b.transitions(), 8);
}

// The memory estimate (validation, before anything opens) is what allocate() takes.
TEST(ReplayBuffer, BytesForIsWhatTheFirstWriteAllocates) {
  for (const auto& [capacity, envs] : {std::pair{8, 2}, std::pair{3, 1}, std::pair{16, 4}}) {
    ReplayBuffer b(config(capacity, envs));
    EXPECT_EQ(b.bytes(), 0);
    write_tagged(b, 0);
    EXPECT_EQ(b.bytes(), ReplayBuffer::bytes_for(b.config())) << capacity << " " << envs;
    EXPECT_GT(b.bytes(), 0);
  }
  ReplayConfig huge = config(1000000000, 1);
  huge.episode_length = 1000000;
  huge.agents = 64;
  huge.obs_dim = 384;
  EXPECT_EQ(ReplayBuffer::bytes_for(huge), std::numeric_limits<int64_t>::max());
}

TEST(ReplayBuffer, WrapsKeepingTheNewestEpisodes) {
  ReplayBuffer b(config(5, 2));  // capacity not a multiple of E: slots wrap mid-group
  for (int g = 0; g < 4; ++g) write_tagged(b, 2 * g);  // ids 0..7
  EXPECT_EQ(b.size(), 5);
  EXPECT_EQ(b.total_pushed(), 8);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(id_of(b, b.slot_of(k)), 3 + k) << k;  // oldest first
}

TEST(ReplayBuffer, OpenEpisodesAreNotSampleable) {
  ReplayBuffer b(config(4, 2));
  write_tagged(b, 0);
  write_tagged(b, 2);
  ASSERT_TRUE(b.begin_episodes().ok());  // full: the two oldest leave now
  EXPECT_EQ(b.size(), 2);
  for (int k = 0; k < 2; ++k) EXPECT_EQ(id_of(b, b.slot_of(k)), 2 + k);
  EXPECT_FALSE(b.begin_episodes().ok());
  EXPECT_FALSE(b.commit().ok());  // no step written
}

TEST(ReplayBuffer, StepOrderIsEnforced) {
  ReplayBuffer b(config(4, 1));
  ASSERT_TRUE(b.begin_episodes().ok());
  std::vector<float> obs(6), rew(2);
  std::vector<int32_t> act(2), term(1);
  EXPECT_FALSE(b.write_step(1, obs.data(), act.data(), rew.data(), term.data()).ok());
  EXPECT_TRUE(b.write_step(0, obs.data(), act.data(), rew.data(), term.data()).ok());
}

TEST(ReplayBuffer, TransitionsDeriveNextObservationAndState) {
  ReplayBuffer b(config(6, 2));
  write_tagged(b, 0);
  write_tagged(b, 2);
  TransitionBatch batch(b.config(), 32);
  b.sample_transitions(rng::StreamKey::make(7, 1, 0, 0), 32, batch);
  ASSERT_EQ(batch.rows, 32);
  const int N = 2, D = 3, T = 4;
  for (int r = 0; r < batch.rows; ++r) {
    const int64_t j = batch.drawn[r];
    const int id = static_cast<int>(j / T), t = static_cast<int>(j % T);  // k == id here
    for (int i = 0; i < N; ++i) {
      for (int d = 0; d < D; ++d) {
        EXPECT_EQ(batch.obs((r * N + i), d), tag(id, t, i, d));
        EXPECT_EQ(batch.next_obs((r * N + i), d), tag(id, t + 1, i, d));
      }
      EXPECT_EQ(batch.actions[r * N + i], id * 10 + t);
      EXPECT_EQ(batch.rewards[r * N + i], -static_cast<float>(id) - 0.5f * i);
    }
    EXPECT_EQ(batch.terminated[r], (t == T - 1 && id % 2 == 1) ? 1.0f : 0.0f);
    // The state of row r is its N observations side by side: obs data rows r*N .. r*N+N-1.
    EXPECT_EQ(batch.obs.data()[(r * N + 1) * D], tag(id, t, 1, 0));
  }
}

TEST(ReplayBuffer, EpisodesAreTimeMajor) {
  ReplayBuffer b(config(6, 2));
  write_tagged(b, 0);
  write_tagged(b, 2);
  EpisodeBatch batch(b.config(), 5);
  b.sample_episodes(rng::StreamKey::make(3, 1, 2, 0), 5, batch);
  ASSERT_EQ(batch.rows, 5);
  const int B = 5, N = 2, T = 4;
  for (int r = 0; r < B; ++r) {
    const int id = static_cast<int>(batch.drawn[r]);
    for (int t = 0; t <= T; ++t) EXPECT_EQ(batch.obs(((t * B + r) * N + 1), 2), tag(id, t, 1, 2));
    for (int t = 0; t < T; ++t) EXPECT_EQ(batch.actions[(t * B + r) * N], id * 10 + t);
  }
}

TEST(ReplayBuffer, EmptyBufferSamplesNothing) {
  ReplayBuffer b(config(4, 1));
  TransitionBatch batch(b.config(), 8);
  b.sample_transitions(rng::StreamKey::make(1, 1, 0, 0), 8, batch);
  EXPECT_EQ(batch.rows, 0);
}

// Uniformity over all committed transitions: chi-square with a fixed seed, 1000 draws per cell.
TEST(ReplayBuffer, TransitionSamplingIsUniform) {
  ReplayBuffer b(config(5, 1));
  for (int id = 0; id < 7; ++id) write_tagged(b, id);  // wrapped: 5 episodes x 4 steps = 20 cells
  const int cells = 20, per_batch = 200, batches = 100;
  std::vector<int> count(cells, 0);
  TransitionBatch batch(b.config(), per_batch);
  for (int u = 0; u < batches; ++u) {
    b.sample_transitions(rng::StreamKey::make(11, 5, static_cast<uint64_t>(u), 0), per_batch,
                         batch);
    for (int r = 0; r < batch.rows; ++r) ++count[static_cast<size_t>(batch.drawn[r])];
  }
  const double expected = static_cast<double>(per_batch) * batches / cells;
  double chi2 = 0;
  for (int c : count) chi2 += (c - expected) * (c - expected) / expected;
  EXPECT_LT(chi2, 43.8);  // 99.9% quantile of chi-square with 19 degrees of freedom
  EXPECT_GT(chi2, 3.0);   // far too even would mean it is not drawing at random
}

TEST(ReplayBuffer, SameKeysSameDraws) {
  ReplayBuffer b(config(6, 2));
  write_tagged(b, 0);
  TransitionBatch x(b.config(), 16), y(b.config(), 16);
  b.sample_transitions(rng::StreamKey::make(5, 9, 3, 1), 16, x);
  b.sample_transitions(rng::StreamKey::make(5, 9, 3, 1), 16, y);
  EXPECT_EQ(x.drawn, y.drawn);
  b.sample_transitions(rng::StreamKey::make(5, 9, 3, 2), 16, y);
  EXPECT_NE(x.drawn, y.drawn);
}

TEST(ReplayBuffer, PartiallyFilledBufferRoundTripsBitForBit) {
  ReplayBuffer a(config(10, 2));
  write_tagged(a, 0);
  write_tagged(a, 2);
  StateDict dict;
  a.save(dict, "replay");
  EXPECT_EQ(dict.tensors.at("replay.obs").shape(), Shape({4, 10, 3}));  // only the filled slots

  ReplayBuffer b(config(10, 2));
  ASSERT_TRUE(b.load(dict, "replay").ok());
  EXPECT_EQ(b.size(), a.size());
  EXPECT_EQ(b.head(), a.head());
  EXPECT_EQ(b.total_pushed(), a.total_pushed());
  // Both continue identically: same next write, same samples.
  write_tagged(a, 4);
  write_tagged(b, 4);
  TransitionBatch x(a.config(), 64), y(b.config(), 64);
  a.sample_transitions(rng::StreamKey::make(1, 2, 3, 4), 64, x);
  b.sample_transitions(rng::StreamKey::make(1, 2, 3, 4), 64, y);
  EXPECT_EQ(x.drawn, y.drawn);
  EXPECT_EQ(0, std::memcmp(x.obs.data(), y.obs.data(), sizeof(float) * x.obs.size()));
  EXPECT_EQ(0, std::memcmp(x.next_obs.data(), y.next_obs.data(), sizeof(float) * x.obs.size()));
  EXPECT_EQ(x.actions, y.actions);
  EXPECT_EQ(x.rewards, y.rewards);
  EXPECT_EQ(x.terminated, y.terminated);
  StateDict da, db;
  a.save(da, "r");
  b.save(db, "r");
  for (const auto& [name, t] : da.tensors)
    EXPECT_TRUE(t.bitwise_equal(db.tensors.at(name))) << name;
  EXPECT_EQ(da.ints, db.ints);
}

TEST(ReplayBuffer, WrappedBufferRoundTrips) {
  ReplayBuffer a(config(5, 2));
  for (int g = 0; g < 4; ++g) write_tagged(a, 2 * g);
  StateDict dict;
  a.save(dict, "replay");
  ReplayBuffer b(config(5, 2));
  ASSERT_TRUE(b.load(dict, "replay").ok());
  for (int k = 0; k < 5; ++k) EXPECT_EQ(id_of(b, b.slot_of(k)), 3 + k);
}

TEST(ReplayBuffer, LoadRefusesAnotherShape) {
  ReplayBuffer a(config(10, 2));
  write_tagged(a, 0);
  StateDict dict;
  a.save(dict, "replay");
  ReplayConfig other = config(10, 2);
  other.obs_dim = 4;
  ReplayBuffer b(other);
  const Status s = b.load(dict, "replay");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("replay.obs"), std::string::npos) << s.message();
  ReplayBuffer small(config(3, 2));
  const Status cap = small.load(dict, "replay");
  ASSERT_FALSE(cap.ok());
  EXPECT_NE(cap.message().find("10 episodes, this one holds 3"), std::string::npos)
      << cap.message();
}

// A checkpoint whose checksums hold can still carry actions the env does not have (written by
// another build, or by hand); the learner would index Q values with them. Load refuses them.
TEST(ReplayBuffer, LoadRefusesActionsOutsideTheEnvAndBadTerminationFlags) {
  ReplayConfig c = config(10, 2);
  c.actions = 64;  // write_tagged's actions are below 64
  ReplayBuffer a(c);
  write_tagged(a, 0);
  write_tagged(a, 2);
  StateDict dict;
  a.save(dict, "replay");
  ReplayBuffer ok(c);
  ASSERT_TRUE(ok.load(dict, "replay").ok());

  for (int32_t bad : {64, -1, 1 << 30}) {
    StateDict d = dict;
    d.tensors.at("replay.actions").data<int32_t>()[5] = bad;
    ReplayBuffer b(c);
    const Status s = b.load(d, "replay");
    ASSERT_FALSE(s.ok()) << bad;
    EXPECT_NE(s.message().find("'replay.actions' holds action " + std::to_string(bad) +
                               " at element 5; the env has 64 actions (0 .. 63)"),
              std::string::npos)
        << s.message();
    EXPECT_EQ(b.size(), 0);
  }
  StateDict d = dict;
  d.tensors.at("replay.terminated").data<int32_t>()[3] = 2;
  ReplayBuffer b(c);
  const Status s = b.load(d, "replay");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("'replay.terminated' holds 2 at element 3"), std::string::npos)
      << s.message();
}

}  // namespace
}  // namespace mf::rl
