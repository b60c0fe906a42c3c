// The GACRL plugin through the graph on pipelines/gacrl_smoke.json cut to 3 schedule episodes
// (kShort; 600 env steps, 3 actor and 3 critic updates): 1 and 2 threads give the same bits, a
// checkpoint taken mid-run (adaptive exploration included) resumes to the uninterrupted run's
// state, a rebuilt GACRL library swaps in a running process keeping the networks, a MAPPO ->
// GACRL swap is refused, evaluation is greedy (actions and messages) and repeatable, the
// ablation switches change what they say, and the encoder's local view reaches both networks.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "graph/plugin_swap.h"
#include "tests/plugins/plugin_session.h"
#include "tools/train/evaluator.h"
#include "tools/train/train_session.h"

namespace mf::test {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string> kShort = {"schedule.episodes=3"};

std::unique_ptr<train::TrainSession> session_of(const std::string& file, int threads,
                                                const std::vector<std::string>& sets = kShort) {
  return shipped_session(file, threads, sets);
}

TEST(GacrlSmoke, OneAndTwoThreadsGiveTheSameBits) {
  auto one = session_of("gacrl_smoke.json", 1), two = session_of("gacrl_smoke.json", 2);
  ASSERT_NE(one, nullptr);
  ASSERT_NE(two, nullptr);
  run_to_end(*one);
  run_to_end(*two);
  EXPECT_EQ(one->counters().gradient_steps, 2 * 3 * 5 * 4);  // (actor + critic) x 3 x epochs x mb
  EXPECT_EQ(one->counters().gradient_steps, two->counters().gradient_steps);
  for (const char* r : {"actor", "critic", "exploration"})
    expect_same(state_of(one->runtime(), r), state_of(two->runtime(), r), r);
  expect_same_bytes(log_rows(one->runtime()), log_rows(two->runtime()));
}

TEST(GacrlSmoke, TrainingMovesBothNetworksAndLogsTheCoefficient) {
  auto s = session_of("gacrl_smoke.json", 2);
  ASSERT_NE(s, nullptr);
  const StateDict actor0 = state_of(s->runtime(), "actor"),
                  critic0 = state_of(s->runtime(), "critic");
  run_to_end(*s);
  EXPECT_TRUE(tensors_differ(actor0, state_of(s->runtime(), "actor")));
  EXPECT_TRUE(tensors_differ(critic0, state_of(s->runtime(), "critic")));
  const EpisodeReporter* log = reporter(s->runtime());
  ASSERT_NE(log, nullptr);
  const auto& cols = log->columns();
  const auto it = std::find(cols.begin(), cols.end(), "entropy_coef");
  ASSERT_NE(it, cols.end());
  const size_t c = static_cast<size_t>(it - cols.begin());
  // Episode 0 logs the initial coefficient; after two adapt steps (the first only sets the
  // baseline) the coefficient has moved by a factor of decay or raise.
  EXPECT_DOUBLE_EQ(log->row(0)[c], 0.01);
  const double last = log->row(log->num_rows() - 1)[c];
  EXPECT_TRUE(std::abs(last - 0.01 * 0.95) < 1e-12 || std::abs(last - 0.01 * 1.1) < 1e-12) << last;
  const StateDict ex = state_of(s->runtime(), "exploration");
  EXPECT_EQ(ex.ints.at("exploration.updates"), 3);
}

TEST(GacrlSmoke, ResumedCheckpointEndsBitwiseWhereAnUninterruptedRunDoes) {
  const std::vector<std::string> five = {"schedule.episodes=5"};
  const fs::path dir =
      fs::temp_directory_path() / ("mf_gacrl_resume_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string ckpt = (dir / "two.ckpt").string();
  auto a = session_of("gacrl_smoke.json", 1, five);
  ASSERT_NE(a, nullptr);
  for (int e = 0; e < 2; ++e) ASSERT_TRUE(a->run_episode().ok());
  ASSERT_TRUE(a->save_checkpoint(ckpt, nullptr).ok());
  run_to_end(*a);

  auto b = session_of("gacrl_smoke.json", 2, five);
  ASSERT_NE(b, nullptr);
  Status st = b->load_checkpoint(ckpt, nullptr);
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(b->next_episode(), 2);
  run_to_end(*b);
  for (const char* r : {"actor", "critic", "exploration"})
    expect_same(state_of(a->runtime(), r), state_of(b->runtime(), r), r);
  fs::remove_all(dir);
}

TEST(GacrlSwap, ARebuiltGacrlSwapsInKeepingTheNetworks) {
  auto a = session_of("gacrl_smoke.json", 1, {"schedule.episodes=4"}),
       ref = session_of("gacrl_smoke.json", 1, {"schedule.episodes=4"});
  ASSERT_NE(a, nullptr);
  ASSERT_NE(ref, nullptr);
  for (int e = 0; e < 2; ++e) {
    ASSERT_TRUE(a->run_episode().ok());
    ASSERT_TRUE(ref->run_episode().ok());
  }
  const StateDict actor = state_of(a->runtime(), "actor"),
                  critic = state_of(a->runtime(), "critic");
  const fs::path dir =
      fs::temp_directory_path() / ("mf_gacrl_rebuilt_" + std::to_string(::getpid()));
  auto report = swap_in_rebuilt(a->runtime(), "gacrl", dir);
  ASSERT_TRUE(report.ok()) << report.status().message();
  EXPECT_EQ(report.value().resources.size(), 4u);  // actor, critic, rollout, exploration
  expect_same(actor, state_of(a->runtime(), "actor"), "actor after swap");
  expect_same(critic, state_of(a->runtime(), "critic"), "critic after swap");
  run_to_end(*a);
  run_to_end(*ref);
  expect_same(state_of(ref->runtime(), "actor"), state_of(a->runtime(), "actor"), "trained on");
  fs::remove_all(dir);
}

TEST(GacrlSwap, MappoToGacrlIsRefused) {
  auto m = session_of("mappo_smoke.json", 1, {});
  ASSERT_NE(m, nullptr);
  ASSERT_TRUE(m->run_episode().ok());
  const StateDict actor = state_of(m->runtime(), "actor");
  PluginLoader& loader = PipelineEnv::get().loader;
  auto report = m->runtime().swap_with([&](SwapTarget& target, const TickInfo& tick) {
    return loader.hot_swap("mappo", "gacrl", target, tick);
  });
  ASSERT_FALSE(report.ok());
  const std::string msg = report.status().message();
  EXPECT_NE(msg.find("gacrl"), std::string::npos) << msg;
  EXPECT_NE(msg.find("mappo.actor"), std::string::npos) << msg;
  expect_same(actor, state_of(m->runtime(), "actor"), "actor after the refused swap");
  ASSERT_TRUE(m->run_episode().ok());
}

double eval_raw_return(train::TrainSession& s, int episodes) {
  train::EvalOptions eo;
  eo.episodes = episodes;
  eo.load_plugin = PipelineEnv::get().loader.pipeline_hook();
  auto ev = train::Evaluator::create(s.pipeline(), PipelineEnv::get().registry, eo);
  EXPECT_TRUE(ev.ok()) << ev.status().message();
  if (!ev.ok()) return 0;
  auto r = ev.value()->evaluate(s.runtime());
  EXPECT_TRUE(r.ok()) << r.status().message();
  return r.ok() ? r.value().metrics.at("raw_return").mean : 0;
}

TEST(GacrlEvaluation, IsGreedyAndRepeatable) {
  auto s = session_of("gacrl_smoke.json", 2);
  ASSERT_NE(s, nullptr);
  run_to_end(*s);
  const double first = eval_raw_return(*s, 8), again = eval_raw_return(*s, 8);
  EXPECT_EQ(first, again);
  // The derived evaluation pipeline sets both greedy switches.
  train::EvalOptions eo;
  eo.episodes = 8;
  eo.load_plugin = PipelineEnv::get().loader.pipeline_hook();
  auto ev = train::Evaluator::create(s->pipeline(), PipelineEnv::get().registry, eo);
  ASSERT_TRUE(ev.ok());
  const Pipeline& p = ev.value()->pipeline();
  const GraphSpec& step = p.graphs[static_cast<size_t>(p.graph_index("step"))];
  for (const char* node : {"act", "message_pass"}) {
    const int i = step.node_index(node);
    ASSERT_GE(i, 0) << node;
    EXPECT_EQ(step.nodes[static_cast<size_t>(i)].params.at("greedy"), true) << node;
  }
}

// eval --record: the first episodes step by step, with edges exactly between the agents closer
// than the radius (from the recorded positions) and symbols from the alphabet.
TEST(GacrlEvaluation, RecordsPositionsActionsEdgesAndSymbols) {
  auto s = session_of("gacrl_smoke.json", 2);
  ASSERT_NE(s, nullptr);
  run_to_end(*s);
  train::EvalOptions eo;
  eo.episodes = 8;
  eo.record = 2;
  eo.load_plugin = PipelineEnv::get().loader.pipeline_hook();
  auto ev = train::Evaluator::create(s->pipeline(), PipelineEnv::get().registry, eo);
  ASSERT_TRUE(ev.ok()) << ev.status().message();
  auto r = ev.value()->evaluate(s->runtime());
  ASSERT_TRUE(r.ok()) << r.status().message();
  const nlohmann::ordered_json& rec = r.value().record;
  ASSERT_EQ(rec.at("episodes").size(), 2u);
  EXPECT_EQ(rec.at("agents"), 3);
  int edges = 0;
  for (const auto& ep : rec.at("episodes")) {
    EXPECT_EQ(ep.at("landmarks").size(), 3u);
    ASSERT_EQ(ep.at("frames").size(), 25u);
    for (const auto& f : ep.at("frames")) {
      const auto& a = f.at("agents");
      std::set<std::pair<int, int>> heard;
      for (const auto& e : f.at("edges")) heard.insert({e.at(0).get<int>(), e.at(1).get<int>()});
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          if (i == j) continue;
          const double d = std::hypot(a[j][0].get<double>() - a[i][0].get<double>(),
                                      a[j][1].get<double>() - a[i][1].get<double>());
          EXPECT_EQ(heard.count({j, i}) == 1, d < 1.5) << d;
        }
      edges += static_cast<int>(heard.size());
      for (const auto& sym : f.at("symbols")) {
        EXPECT_GE(sym.get<int>(), 0);
        EXPECT_LT(sym.get<int>(), 8);
      }
      EXPECT_EQ(f.at("actions").size(), 3u);
    }
  }
  EXPECT_GT(edges, 0);
  // Asking for more recorded episodes than the evaluation has is refused when building.
  eo.record = 9;
  EXPECT_FALSE(train::Evaluator::create(s->pipeline(), PipelineEnv::get().registry, eo).ok());
}

// The ablation switches: no edges (messages off) and no VAE term give other trained actors than
// the full method from the same seed, and fixed exploration keeps the coefficient.
TEST(GacrlAblations, EachSwitchChangesTheRun) {
  auto full = session_of("gacrl_smoke.json", 2);
  auto silent = session_of("gacrl_smoke.json", 2,
                           {"schedule.episodes=3", "resources.actor.params.messages=false"});
  auto no_vae = session_of("gacrl_smoke.json", 2,
                           {"schedule.episodes=3", "resources.actor.params.vae_coef=0"});
  auto fixed = session_of("gacrl_smoke.json", 2,
                          {"schedule.episodes=3", "resources.exploration.params.adaptive=false"});
  for (auto* s : {full.get(), silent.get(), no_vae.get(), fixed.get()}) {
    ASSERT_NE(s, nullptr);
    run_to_end(*s);
  }
  const StateDict a = state_of(full->runtime(), "actor");
  EXPECT_TRUE(tensors_differ(a, state_of(silent->runtime(), "actor")));
  EXPECT_TRUE(tensors_differ(a, state_of(no_vae->runtime(), "actor")));
  const StateDict ex = state_of(fixed->runtime(), "exploration");
  EXPECT_EQ(ex.scalars.at("exploration.value"), 0.01);
  EXPECT_EQ(ex.ints.at("exploration.updates"), 0);
}

// The encoder's local view reaches both networks: one as large as the team (3 landmarks, 2
// other agents at N = 3) keeps every entity, so training is the same bits; a smaller one (the
// 2 nearest landmarks) trains other networks.
TEST(GacrlLocalView, AsLargeAsTheTeamItChangesNothingSmallerItChangesTheRun) {
  const std::vector<std::string> view = {
      "schedule.episodes=3", "resources.actor.params.nearest_landmarks=3",
      "resources.actor.params.nearest_agents=2", "resources.critic.params.nearest_landmarks=3",
      "resources.critic.params.nearest_agents=2"};
  auto all = session_of("gacrl_smoke.json", 2), same = session_of("gacrl_smoke.json", 2, view);
  auto two = session_of("gacrl_smoke.json", 2,
                        {"schedule.episodes=3", "resources.actor.params.nearest_landmarks=2",
                         "resources.critic.params.nearest_landmarks=2"});
  for (auto* s : {all.get(), same.get(), two.get()}) {
    ASSERT_NE(s, nullptr);
    run_to_end(*s);
  }
  for (const char* r : {"actor", "critic"}) {
    expect_same(state_of(all->runtime(), r), state_of(same->runtime(), r), r);
    EXPECT_TRUE(tensors_differ(state_of(all->runtime(), r), state_of(two->runtime(), r))) << r;
  }
  expect_same_bytes(log_rows(all->runtime()), log_rows(same->runtime()));
}

}  // namespace
}  // namespace mf::test
