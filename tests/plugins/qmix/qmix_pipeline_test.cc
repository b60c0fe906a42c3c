// The QMIX plugin through the graph on pipelines/qmix_smoke.json cut to 6 schedule episodes
// (kShort; 2,400 env steps, 20 gradient steps): 1 and 2 threads give the same
// bits, a checkpoint taken mid-run (replay included) resumes to the uninterrupted run's state,
// a rebuilt QMIX library swaps in a running process keeping networks and replay, a MAPPO -> QMIX
// swap is refused saying why, and evaluation allocates no replay.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "graph/plugin_swap.h"
#include "tests/plugins/plugin_session.h"
#include "tools/train/evaluator.h"
#include "tools/train/train_session.h"

namespace mf::test {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string> kShort = {"schedule.episodes=6"};

std::unique_ptr<train::TrainSession> session_of(const std::string& file, int threads,
                                                const std::vector<std::string>& sets = kShort) {
  return shipped_session(file, threads, sets);
}

TEST(QmixSmoke, OneAndTwoThreadsGiveTheSameBits) {
  auto one = session_of("qmix_smoke.json", 1), two = session_of("qmix_smoke.json", 2);
  ASSERT_NE(one, nullptr);
  ASSERT_NE(two, nullptr);
  while (!one->done()) ASSERT_TRUE(one->run_episode().ok());
  while (!two->done()) ASSERT_TRUE(two->run_episode().ok());
  EXPECT_GT(one->counters().gradient_steps, 0);
  EXPECT_EQ(one->counters().gradient_steps, two->counters().gradient_steps);
  expect_same(state_of(one->runtime(), "learner"), state_of(two->runtime(), "learner"), "learner");
  expect_same(state_of(one->runtime(), "replay"), state_of(two->runtime(), "replay"), "replay");
  expect_same_bytes(log_rows(one->runtime()), log_rows(two->runtime()));
}

// Trains qmix_smoke with `sets` on 1 and 2 threads: the same learner bits and episode logs;
// returns the learner's state.
StateDict expect_thread_independent(const std::vector<std::string>& sets, const std::string& what) {
  auto one = session_of("qmix_smoke.json", 1, sets), two = session_of("qmix_smoke.json", 2, sets);
  EXPECT_NE(one, nullptr);
  EXPECT_NE(two, nullptr);
  if (one == nullptr || two == nullptr) return {};
  while (!one->done()) EXPECT_TRUE(one->run_episode().ok());
  while (!two->done()) EXPECT_TRUE(two->run_episode().ok());
  EXPECT_GT(one->counters().gradient_steps, 0);
  StateDict a = state_of(one->runtime(), "learner");
  expect_same(a, state_of(two->runtime(), "learner"), what);
  expect_same_bytes(log_rows(one->runtime()), log_rows(two->runtime()));
  return a;
}

// The recurrent agent (hidden state carried by qmix.act, episodes unrolled by the update).
TEST(QmixSmoke, GruAgentGivesTheSameBitsWithOneAndTwoThreads) {
  const StateDict a = expect_thread_independent(
      {"schedule.episodes=4", "resources.learner.params.agent=gru"}, "gru learner");
  EXPECT_TRUE(a.tensors.count("params/agent.gru.wx"));
}

// The entity agent (an entity encoder's latent and the id into the MLP); its encoder is in the
// learner's state.
TEST(QmixSmoke, EntityAgentGivesTheSameBitsWithOneAndTwoThreads) {
  const StateDict a = expect_thread_independent(
      {"schedule.episodes=4", "resources.learner.params.agent=\"entity\""}, "entity learner");
  EXPECT_TRUE(a.tensors.count("params/agent.encoder.mu.w"));
}

TEST(QmixSmoke, GruAgentRefusesTransitionSampling) {
  LoadResult r = load_shipped(
      "qmix_smoke.json",
      {"resources.learner.params.agent=gru", "graphs.update.update.params.sample=transitions"});
  ASSERT_TRUE(r.ok()) << diagnostics_text(r);
  auto rt = Runtime::create(r.pipeline);
  ASSERT_FALSE(rt.ok());
  EXPECT_NE(rt.status().message().find("set sample to 'episodes'"), std::string::npos)
      << rt.status().message();
}

TEST(QmixSmoke, TrainingMovesTheNetworksAndFillsTheReplay) {
  auto s = session_of("qmix_smoke.json", 2);
  ASSERT_NE(s, nullptr);
  const StateDict before = state_of(s->runtime(), "learner");
  while (!s->done()) ASSERT_TRUE(s->run_episode().ok());
  const StateDict after = state_of(s->runtime(), "learner");
  int changed = 0;
  for (const auto& [k, t] : before.tensors)
    if (k.rfind("params/", 0) == 0 && !t.bitwise_equal(after.tensors.at(k))) ++changed;
  EXPECT_GT(changed, 4);
  const StateDict replay = state_of(s->runtime(), "replay");
  EXPECT_EQ(replay.ints.at("replay.size"), 48);  // 6 schedule episodes x 8 envs
  EXPECT_EQ(replay.ints.at("replay.pushed"), 48);
}

TEST(QmixSmoke, ResumedCheckpointEndsBitwiseWhereAnUninterruptedRunDoes) {
  const fs::path dir = fs::temp_directory_path() / ("mf_qmix_resume_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string ckpt = (dir / "three.ckpt").string();
  auto a = session_of("qmix_smoke.json", 1);
  ASSERT_NE(a, nullptr);
  for (int e = 0; e < 3; ++e) ASSERT_TRUE(a->run_episode().ok());
  ASSERT_TRUE(a->save_checkpoint(ckpt, nullptr).ok());
  while (!a->done()) ASSERT_TRUE(a->run_episode().ok());

  auto b = session_of("qmix_smoke.json", 2);
  ASSERT_NE(b, nullptr);
  Status st = b->load_checkpoint(ckpt, nullptr);
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(b->next_episode(), 3);
  while (!b->done()) ASSERT_TRUE(b->run_episode().ok());
  expect_same(state_of(a->runtime(), "learner"), state_of(b->runtime(), "learner"), "learner");
  expect_same(state_of(a->runtime(), "replay"), state_of(b->runtime(), "replay"), "replay");
  fs::remove_all(dir);
}

// A rebuilt library (a copy of the built plugin at a fresh path) replaces the loaded one in a
// running pipeline at an episode boundary: the networks, optimiser and replay carry over bit for
// bit, and training goes on exactly as without the swap.
TEST(QmixSwap, ARebuiltQmixSwapsInKeepingNetworksAndReplay) {
  auto a = session_of("qmix_smoke.json", 1), ref = session_of("qmix_smoke.json", 1);
  ASSERT_NE(a, nullptr);
  ASSERT_NE(ref, nullptr);
  for (int e = 0; e < 3; ++e) {
    ASSERT_TRUE(a->run_episode().ok());
    ASSERT_TRUE(ref->run_episode().ok());
  }
  const StateDict learner = state_of(a->runtime(), "learner"),
                  replay = state_of(a->runtime(), "replay");
  const fs::path dir =
      fs::temp_directory_path() / ("mf_qmix_rebuilt_" + std::to_string(::getpid()));
  auto report = swap_in_rebuilt(a->runtime(), "qmix", dir);
  ASSERT_TRUE(report.ok()) << report.status().message();
  EXPECT_EQ(report.value().resources.size(), 2u);  // learner, replay
  EXPECT_GE(report.value().nodes.size(), 3u);      // act, store, update
  expect_same(learner, state_of(a->runtime(), "learner"), "learner after swap");
  expect_same(replay, state_of(a->runtime(), "replay"), "replay after swap");
  while (!a->done()) ASSERT_TRUE(a->run_episode().ok());
  while (!ref->done()) ASSERT_TRUE(ref->run_episode().ok());
  expect_same(state_of(ref->runtime(), "learner"), state_of(a->runtime(), "learner"), "trained on");
  fs::remove_all(dir);
}

TEST(QmixSwap, MappoToQmixIsRefusedSayingWhy) {
  auto m = session_of("mappo_smoke.json", 1, {});
  ASSERT_NE(m, nullptr);
  ASSERT_TRUE(m->run_episode().ok());
  const StateDict actor = state_of(m->runtime(), "actor");
  PluginLoader& loader = PipelineEnv::get().loader;
  auto report = m->runtime().swap_with([&](SwapTarget& target, const TickInfo& tick) {
    return loader.hot_swap("mappo", "qmix", target, tick);
  });
  ASSERT_FALSE(report.ok());
  const std::string msg = report.status().message();
  EXPECT_NE(msg.find("qmix"), std::string::npos) << msg;
  EXPECT_NE(msg.find("mappo.actor"), std::string::npos) << msg;
  // Nothing changed: MAPPO trains on.
  expect_same(actor, state_of(m->runtime(), "actor"), "actor after the refused swap");
  ASSERT_TRUE(m->run_episode().ok());
}

TEST(QmixEvaluation, IsGreedyAndAllocatesNoReplay) {
  auto s = session_of("qmix_smoke.json", 2);
  ASSERT_NE(s, nullptr);
  while (!s->done()) ASSERT_TRUE(s->run_episode().ok());
  train::EvalOptions eo;
  eo.episodes = 8;
  eo.load_plugin = PipelineEnv::get().loader.pipeline_hook();
  auto ev = train::Evaluator::create(s->pipeline(), PipelineEnv::get().registry, eo);
  ASSERT_TRUE(ev.ok()) << ev.status().message();
  auto first = ev.value()->evaluate(s->runtime());
  ASSERT_TRUE(first.ok()) << first.status().message();
  auto again = ev.value()->evaluate(s->runtime());
  ASSERT_TRUE(again.ok());
  // Greedy and seeded by the evaluation seed: the same numbers twice.
  EXPECT_EQ(first.value().metrics.at("raw_return").mean,
            again.value().metrics.at("raw_return").mean);
  const StateDict replay = state_of(ev.value()->runtime(), "replay");
  EXPECT_EQ(replay.ints.at("replay.slots"), 0);  // nothing stored, nothing allocated
}

}  // namespace
}  // namespace mf::test
