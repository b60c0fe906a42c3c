// IPPO -> MAPPO swaps at an episode boundary (over resource slots, and in place in a running
// Runtime via swap_with) that keep the actor and rebuild the critic. (Learning through the graph
// is tests/learning.)
#include <gtest/gtest.h>

#include <deque>
#include <string>
#include <vector>

#include "graph/plugin_swap.h"
#include "tests/pipelines/pipeline_env.h"

namespace mf::test {
namespace {

// Runs one schedule episode (curriculum, reset, the step graph max_cycles times, update).
Status run_episode(Runtime& rt, int64_t episode, int64_t steps) {
  MF_RETURN_IF_ERROR(rt.run_graph("curriculum", episode, 0));
  MF_RETURN_IF_ERROR(rt.run_graph("reset", episode, 0));
  MF_RETURN_IF_ERROR(rt.run_ticks("step", steps, episode));
  return rt.run_graph("update", episode, 0);
}

bool same_tensors(const StateDict& a, const StateDict& b) {
  if (a.tensors.size() != b.tensors.size() || a.scalars != b.scalars) return false;
  for (const auto& [k, t] : a.tensors) {
    auto it = b.tensors.find(k);
    if (it == b.tensors.end() || !t.bitwise_equal(it->second)) return false;
  }
  return true;
}

// IPPO trains two episodes; at the boundary its actor / critic / rollout resources are moved
// onto MAPPO's through PluginLoader::hot_swap (state handed over by save_state -> load_state),
// then a MAPPO runtime takes the swapped resources' state and trains on.
TEST(PpoPipelineSwap, IppoToMappoKeepsTheActorAndRebuildsTheCritic) {
  LoadResult ippo = load_shipped("ippo_smoke.json");
  ASSERT_TRUE(ippo.ok()) << diagnostics_text(ippo);
  auto a = Runtime::create(ippo.pipeline);
  ASSERT_TRUE(a.ok()) << a.status().message();
  const int64_t steps = 25;
  for (int64_t e = 0; e < 2; ++e) ASSERT_TRUE(run_episode(*a.value(), e, steps).ok());

  // Live resource slots holding IPPO's trained state.
  PipelineEnv& env = PipelineEnv::get();
  const Pipeline& p = *ippo.pipeline;
  std::deque<ResourceSlot> slots;
  SwapTarget target;
  StateDict actor_before;
  for (const char* name : {"actor", "critic", "rollout"}) {
    const ResourceSpec& spec = p.resources[static_cast<size_t>(p.resource_index(name))];
    ResourceSlot& s = slots.emplace_back();
    s.entry = env.registry.acquire_resource(spec.type);
    ASSERT_NE(s.entry, nullptr) << spec.type;
    s.context.name = name;
    s.context.type_key = spec.type;
    s.context.params = &spec.params;
    s.context.seed = p.seed;
    s.context.pipeline = &p.canonical;
    // Each PPO resource depends on the env (parameter `env`), opened before it.
    s.context.dependencies = {{"env", "mf.env_shape", spec.params.at("env").get<std::string>(),
                               a.value()->resource("env")}};
    auto made = s.entry->factory(s.context);
    ASSERT_TRUE(made.ok()) << made.status().message();
    s.resource = std::move(made).value();
    ASSERT_TRUE(s.resource->open(s.context).ok()) << name;
    StateDict st;
    ASSERT_TRUE(a.value()->resource(name)->save_state(st).ok());
    ASSERT_TRUE(s.resource->load_state(st).ok()) << name;
    if (std::string(name) == "actor") actor_before = st;
    target.resources.push_back(&s);
  }
  StateDict critic_before;
  ASSERT_TRUE(slots[1].resource->save_state(critic_before).ok());
  EXPECT_EQ(critic_before.strings.at("critic_kind"), "independent");

  TickInfo tick;
  tick.seed = p.seed;
  tick.episode = 2;
  auto swapped = env.loader.hot_swap("ippo", "mappo", target, tick);
  ASSERT_TRUE(swapped.ok()) << swapped.status().message();
  ASSERT_EQ(swapped.value().resources.size(), 3u);
  EXPECT_EQ(slots[0].entry->contract.type_key, "mappo.actor");
  EXPECT_EQ(slots[1].entry->contract.type_key, "mappo.critic");

  // The actor is bit-for-bit the trained IPPO actor; the critic is a fresh centralised one.
  StateDict actor_after, critic_after;
  ASSERT_TRUE(slots[0].resource->save_state(actor_after).ok());
  ASSERT_TRUE(slots[1].resource->save_state(critic_after).ok());
  EXPECT_TRUE(same_tensors(actor_before, actor_after));
  EXPECT_EQ(critic_after.strings.at("critic_kind"), "centralised");
  EXPECT_NE(critic_after.tensors.size(), 0u);
  EXPECT_FALSE(same_tensors(critic_before, critic_after));

  // MAPPO takes over from episode 2 with the swapped state.
  LoadResult mappo = load_shipped("mappo_smoke.json");
  ASSERT_TRUE(mappo.ok()) << diagnostics_text(mappo);
  auto b = Runtime::create(mappo.pipeline);
  ASSERT_TRUE(b.ok()) << b.status().message();
  ASSERT_TRUE(b.value()->resource("actor")->load_state(actor_after).ok());
  ASSERT_TRUE(b.value()->resource("critic")->load_state(critic_after).ok());
  StateDict actor_loaded;
  ASSERT_TRUE(b.value()->resource("actor")->save_state(actor_loaded).ok());
  EXPECT_TRUE(same_tensors(actor_before, actor_loaded));
  for (int64_t e = 2; e < 4; ++e) {
    Status s = run_episode(*b.value(), e, steps);
    ASSERT_TRUE(s.ok()) << s.message();
  }
  const EpisodeReporter* log = reporter(*b.value());
  ASSERT_NE(log, nullptr);
  EXPECT_EQ(log->num_rows(), 2 * 8);
  StateDict actor_trained;
  ASSERT_TRUE(b.value()->resource("actor")->save_state(actor_trained).ok());
  EXPECT_FALSE(same_tensors(actor_before, actor_trained));  // training went on
}

// The same swap inside one running pipeline (Runtime::swap_with over its live slots): the IPPO
// runtime trains two episodes, swaps to MAPPO at the boundary and trains two more.
TEST(PpoPipelineSwap, IppoRuntimeSwapsToMappoInPlaceAtAnEpisodeBoundary) {
  LoadResult ippo = load_shipped("ippo_smoke.json");
  ASSERT_TRUE(ippo.ok()) << diagnostics_text(ippo);
  auto made = Runtime::create(ippo.pipeline);
  ASSERT_TRUE(made.ok()) << made.status().message();
  Runtime& rt = *made.value();
  const int64_t steps = 25;
  for (int64_t e = 0; e < 2; ++e) ASSERT_TRUE(run_episode(rt, e, steps).ok());
  StateDict actor_before, critic_before;
  ASSERT_TRUE(rt.resource("actor")->save_state(actor_before).ok());
  ASSERT_TRUE(rt.resource("critic")->save_state(critic_before).ok());
  EXPECT_EQ(critic_before.strings.at("critic_kind"), "independent");

  PluginLoader& loader = PipelineEnv::get().loader;
  auto report = rt.swap_with([&](SwapTarget& target, const TickInfo& tick) {
    return loader.hot_swap("ippo", "mappo", target, tick);
  });
  ASSERT_TRUE(report.ok()) << report.status().message();
  EXPECT_EQ(report.value().resources.size(), 3u);  // actor, critic, rollout
  EXPECT_GE(report.value().nodes.size(),
            7u);  // act, value, store, bootstrap, advantages, 2 updates

  StateDict actor_after, critic_after;
  ASSERT_TRUE(rt.resource("actor")->save_state(actor_after).ok());
  ASSERT_TRUE(rt.resource("critic")->save_state(critic_after).ok());
  EXPECT_TRUE(same_tensors(actor_before, actor_after));
  EXPECT_EQ(critic_after.strings.at("critic_kind"), "centralised");

  for (int64_t e = 2; e < 4; ++e) {
    Status s = run_episode(rt, e, steps);
    ASSERT_TRUE(s.ok()) << s.message();
  }
  const EpisodeReporter* log = reporter(rt);
  ASSERT_NE(log, nullptr);
  EXPECT_EQ(log->num_rows(), 4 * 8);
  StateDict actor_trained;
  ASSERT_TRUE(rt.resource("actor")->save_state(actor_trained).ok());
  EXPECT_FALSE(same_tensors(actor_before, actor_trained));
}

// An actor's state carries its encoder ("mlp" or "entity"): loading a trained MLP actor into
// an entity-encoder one (a checkpoint of the other architecture, or a swap between the two
// pipelines) keeps the fresh entity actor, whose shapes differ, instead of failing half-way;
// the same architecture loads bit for bit.
TEST(PpoPipelineSwap, AnMlpActorLoadedIntoAnEntityActorIsRebuilt) {
  const std::string entity = "resources.actor.params.encoder=\"entity\"";
  LoadResult mlp_p = load_shipped("mappo_smoke.json");
  LoadResult ent_p = load_shipped("mappo_smoke.json", {entity});
  ASSERT_TRUE(mlp_p.ok() && ent_p.ok()) << diagnostics_text(mlp_p) << diagnostics_text(ent_p);
  auto mlp = Runtime::create(mlp_p.pipeline);
  auto ent = Runtime::create(ent_p.pipeline);
  ASSERT_TRUE(mlp.ok() && ent.ok());
  ASSERT_TRUE(run_episode(*mlp.value(), 0, 25).ok());
  ASSERT_TRUE(run_episode(*ent.value(), 0, 25).ok());
  StateDict trained_mlp, trained_ent, fresh_ent;
  ASSERT_TRUE(mlp.value()->resource("actor")->save_state(trained_mlp).ok());
  ASSERT_TRUE(ent.value()->resource("actor")->save_state(trained_ent).ok());
  EXPECT_EQ(trained_mlp.strings.at("actor_encoder"), "mlp");
  EXPECT_EQ(trained_ent.strings.at("actor_encoder"), "entity");

  auto other = Runtime::create(ent_p.pipeline);
  ASSERT_TRUE(other.ok());
  ASSERT_TRUE(other.value()->resource("actor")->save_state(fresh_ent).ok());
  ASSERT_TRUE(other.value()->resource("actor")->load_state(trained_mlp).ok());
  StateDict after;
  ASSERT_TRUE(other.value()->resource("actor")->save_state(after).ok());
  EXPECT_EQ(after.strings.at("actor_encoder"), "entity");
  for (const auto& [key, t] : after.tensors)  // the fresh entity network, not the MLP's values
    if (key.rfind("params/", 0) == 0) {
      EXPECT_TRUE(t.bitwise_equal(fresh_ent.tensors.at(key))) << key;
    }
  ASSERT_TRUE(other.value()->resource("actor")->load_state(trained_ent).ok());
  ASSERT_TRUE(other.value()->resource("actor")->save_state(after).ok());
  EXPECT_TRUE(same_tensors(trained_ent, after));
}

}  // namespace
}  // namespace mf::test
