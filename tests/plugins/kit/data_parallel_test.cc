// Data-parallel training in one process (issue 15): R ranks as threads (thread_ranks), each a
// TrainSession of its own envs of the job, against one session of all the envs with the same
// update blocks. Every episode's metrics and the trained networks (weights, Adam moments,
// ValueNorm, step counters) must be the same bits.
#include <gtest/gtest.h>

#include <bit>
#include <string>
#include <thread>
#include <vector>

#include "graph/testing/thread_collective.h"
#include "tests/pipelines/pipeline_env.h"
#include "tools/train/train_session.h"

namespace mf::test {
namespace {

using train::TrainSession;

struct Trained {
  std::string error;
  StateDict networks;                     // resources.actor.* and resources.critic.*
  std::vector<std::vector<double>> rows;  // the episode log, in the order it was written
};

// Trains a loaded pipeline to the end of its schedule, as one rank of `collective` (or alone).
// Loading stays on the test's thread (the plugin loader is shared).
Trained train(const LoadResult& r, int threads, std::shared_ptr<Collective> collective = nullptr) {
  Trained out;
  if (!r.ok()) {
    out.error = diagnostics_text(r);
    return out;
  }
  train::SessionOptions o;
  o.threads = threads;
  o.collective = std::move(collective);
  auto s = TrainSession::create(r.pipeline, o);
  if (!s.ok()) {
    out.error = s.status().message();
    return out;
  }
  while (!s.value()->done())
    if (Status st = s.value()->run_episode(); !st.ok()) {
      out.error = st.message();
      return out;
    }
  StateDict all;
  if (Status st = s.value()->runtime().save_state(all); !st.ok()) out.error = st.message();
  for (const char* res : {"actor", "critic"})
    out.networks.merge_prefixed(res, all.sub(std::string("resources.") + res));
  const EpisodeReporter* log = reporter(s.value()->runtime());
  for (int64_t i = 0; log != nullptr && i < log->num_rows(); ++i)
    out.rows.emplace_back(log->row(i), log->row(i) + log->columns().size());
  return out;
}

Trained train(const std::string& file, const std::vector<std::string>& sets, int threads,
              std::shared_ptr<Collective> collective = nullptr) {
  return train(load_shipped(file, sets), threads, std::move(collective));
}

std::vector<std::string> with_blocks(std::vector<std::string> sets, int blocks) {
  for (const char* res : {"actor", "critic"})
    sets.push_back(std::string("resources.") + res +
                   ".params.update_blocks=" + std::to_string(blocks));
  return sets;
}

// The sets of rank r of R of a job of `envs` envs.
std::vector<std::string> rank_sets(int r, int ranks, int envs) {
  const int per = envs / ranks;
  return {"resources.env.params.envs=" + std::to_string(per),
          "resources.env.params.first_env=" + std::to_string(r * per),
          "resources.env.params.job_envs=" + std::to_string(envs)};
}

void expect_same_networks(const StateDict& a, const StateDict& b) {
  ASSERT_EQ(a.tensors.size(), b.tensors.size());
  for (const auto& [name, t] : a.tensors) {
    auto it = b.tensors.find(name);
    ASSERT_NE(it, b.tensors.end()) << name;
    EXPECT_TRUE(t.bitwise_equal(it->second)) << name;
  }
  EXPECT_EQ(a.ints, b.ints);
  ASSERT_EQ(a.scalars.size(), b.scalars.size());
  for (const auto& [name, v] : a.scalars) {
    auto it = b.scalars.find(name);
    ASSERT_NE(it, b.scalars.end()) << name;
    EXPECT_EQ(std::bit_cast<uint64_t>(v), std::bit_cast<uint64_t>(it->second)) << name;
  }
}

// R ranks of `file` (its 8 envs split evenly, `blocks` update blocks, 2 threads each) against
// one process of the 8 envs with those blocks on 1 thread.
void expect_ranks_equal_one_process(const std::string& file, int ranks, int blocks) {
  constexpr int kEnvs = 8;
  const Trained one = train(file, with_blocks({}, blocks), 1);
  ASSERT_EQ(one.error, "");
  ASSERT_FALSE(one.rows.empty());
  std::vector<Trained> rank(static_cast<size_t>(ranks));
  std::vector<LoadResult> loaded;
  for (int r = 0; r < ranks; ++r)
    loaded.push_back(load_shipped(file, with_blocks(rank_sets(r, ranks, kEnvs), blocks)));
  {
    const auto collectives = testing::thread_ranks(ranks);
    std::vector<std::thread> threads;
    for (int r = 0; r < ranks; ++r)
      threads.emplace_back([&, r] {
        const auto i = static_cast<size_t>(r);
        rank[i] = train(loaded[i], 2, collectives[i]);
      });
    for (auto& t : threads) t.join();
  }
  for (int r = 0; r < ranks; ++r) {
    const Trained& t = rank[static_cast<size_t>(r)];
    ASSERT_EQ(t.error, "") << "rank " << r;
    SCOPED_TRACE("rank " + std::to_string(r));
    expect_same_networks(one.networks, t.networks);
  }
  // The ranks' logs, merged in (episode, env) order: column 0 is the episode, column 1 the
  // rank's env index (its first_env added back).
  std::vector<std::vector<double>> merged;
  const size_t per_rank_episode = static_cast<size_t>(kEnvs / ranks);
  const size_t episodes = rank[0].rows.size() / per_rank_episode;
  for (size_t e = 0; e < episodes; ++e)
    for (int r = 0; r < ranks; ++r)
      for (size_t i = 0; i < per_rank_episode; ++i) {
        std::vector<double> row = rank[static_cast<size_t>(r)].rows.at(e * per_rank_episode + i);
        row[1] += static_cast<double>(r) * static_cast<double>(per_rank_episode);
        merged.push_back(row);
      }
  ASSERT_EQ(merged.size(), one.rows.size());
  for (size_t i = 0; i < merged.size(); ++i)
    for (size_t c = 0; c < merged[i].size(); ++c)
      ASSERT_EQ(std::bit_cast<uint64_t>(merged[i][c]), std::bit_cast<uint64_t>(one.rows[i][c]))
          << "row " << i << " column " << c;
}

TEST(DataParallel, TwoRanksTrainMappoToTheBitsOfOneProcessWithTheirBlocks) {
  expect_ranks_equal_one_process("mappo_smoke.json", 2, 2);
}

TEST(DataParallel, TwoRanksTrainIppoToTheBitsOfOneProcessWithTheirBlocks) {
  expect_ranks_equal_one_process("ippo_smoke.json", 2, 4);
}

TEST(DataParallel, FourRanksOfTwoEnvsEachTrainMappoToTheBitsOfOneProcess) {
  expect_ranks_equal_one_process("mappo_smoke.json", 4, 4);
}

// The update really moves the weights, and the ranks' runs see each other: a rank that trains
// on its own envs only (a job of one rank) ends elsewhere.
TEST(DataParallel, ARankAloneEndsWithOtherWeightsThanTheJob) {
  const Trained one = train("mappo_smoke.json", with_blocks({}, 2), 1);
  const Trained alone = train("mappo_smoke.json", with_blocks(rank_sets(0, 2, 8), 2), 1);
  ASSERT_EQ(one.error, "");
  ASSERT_EQ(alone.error, "") << "a shard of the envs trains on its own too";
  const Tensor& a = one.networks.tensors.at("actor.params/actor.l0.w");
  const Tensor& b = alone.networks.tensors.at("actor.params/actor.l0.w");
  EXPECT_FALSE(a.bitwise_equal(b));
}

TEST(DataParallel, UpdateBlocksThatAreNotAMultipleOfTheRanksAreRefusedNamingTheParameter) {
  const auto collectives = testing::thread_ranks(2);
  const Trained t =
      train("mappo_smoke.json", with_blocks(rank_sets(0, 2, 8), 1), 1, collectives[0]);
  EXPECT_NE(t.error.find("parameter 'update_blocks' (1) must be a multiple of the job's 2 ranks"),
            std::string::npos)
      << t.error;
}

TEST(DataParallel, InputNormalisationIsRefusedNamingTheParameter) {
  const auto collectives = testing::thread_ranks(2);
  std::vector<std::string> sets = with_blocks(rank_sets(0, 2, 8), 2);
  sets.push_back("resources.actor.params.normalize_inputs=true");
  const Trained t = train("mappo_smoke.json", sets, 1, collectives[0]);
  EXPECT_NE(t.error.find("parameter 'normalize_inputs' is not supported in data-parallel"),
            std::string::npos)
      << t.error;
}

TEST(DataParallel, EnvsOutOfRankOrderAreRefusedNamingTheRollout) {
  const auto collectives = testing::thread_ranks(2);
  // Rank 0 holding the job's second half.
  const Trained t =
      train("mappo_smoke.json", with_blocks(rank_sets(1, 2, 8), 2), 1, collectives[0]);
  EXPECT_NE(t.error.find("rank 0 of 2 holds envs [4, 8) of 8"), std::string::npos) << t.error;
}

TEST(DataParallel, EnvsOutsideTheJobAreRefusedByTheEnv) {
  LoadResult r = load_shipped("mappo_smoke.json",
                              {"resources.env.params.envs=4", "resources.env.params.first_env=6",
                               "resources.env.params.job_envs=8"});
  std::string text = r.ok() ? "" : diagnostics_text(r);
  if (r.ok()) {
    auto s = TrainSession::create(r.pipeline);
    text = s.ok() ? "" : s.status().message();
  }
  EXPECT_NE(text.find("[6, 10) must lie inside the job's job_envs = 8"), std::string::npos) << text;
}

}  // namespace
}  // namespace mf::test
