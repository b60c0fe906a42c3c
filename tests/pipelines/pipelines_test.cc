// Every shipped pipeline validates; the MAPPO / IPPO smoke pipelines run through the Runtime and
// log bitwise-identical episodes with 1 and 2 threads.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "operators/nn/simd.h"
#include "tests/pipelines/pipeline_env.h"
#include "tools/train/open_check.h"

namespace mf::test {
namespace {

namespace fs = std::filesystem;

// Files meant to be extended, not run (their schedule names graphs they do not define).
bool is_base(const std::string& name) {
  return name.find("base") != std::string::npos;
}

TEST(ShippedPipelines, EveryPipelineValidates) {
  int checked = 0;
  for (const auto& e : fs::directory_iterator(std::string(MF_SOURCE_DIR) + "/pipelines")) {
    const std::string name = e.path().filename().string();
    if (e.path().extension() != ".json" || is_base(name)) continue;
    LoadResult r = load_shipped(name);
    EXPECT_TRUE(r.ok()) << name << ":\n" << diagnostics_text(r);
    ++checked;
  }
  EXPECT_GE(checked, 8);  // at least mappo/ippo x {report, smoke, converge} + learn + others
}

TEST(ShippedPipelines, AlgorithmPipelinesLoadTheirPlugin) {
  for (const char* f : {"mappo.json", "ippo.json", "mappo_converge.json", "ippo_converge.json"}) {
    LoadResult r = load_shipped(f);
    ASSERT_TRUE(r.ok()) << f << ":\n" << diagnostics_text(r);
    ASSERT_EQ(r.pipeline->plugins.size(), 1u) << f;
    EXPECT_NE(PipelineEnv::get().loader.find_loaded(r.pipeline->plugins[0]), nullptr) << f;
  }
}

bool has_diagnostic(const LoadResult& r, const std::string& pointer, const std::string& part) {
  for (const auto& d : r.diagnostics)
    if (d.pointer == pointer && d.message.find(part) != std::string::npos) return true;
  return false;
}

// The PPO resources declare `env` as a dependency on mf.env_shape: a name that is not a resource,
// or a resource that is not an environment, is refused by validation (not only at run time).
TEST(ShippedPipelines, PpoResourcesRefuseAMissingOrWrongEnv) {
  for (const char* f : {"mappo.json", "ippo.json"}) {
    LoadResult missing = load_shipped(f, {"resources.actor.params.env=enb"});
    EXPECT_FALSE(missing.ok()) << f;
    EXPECT_TRUE(has_diagnostic(missing, "/resources/actor/params/env",
                               "parameter 'env' of resource 'actor' names 'enb', which is not a "
                               "resource of the pipeline"))
        << f << ":\n"
        << diagnostics_text(missing);
    LoadResult wrong = load_shipped(f, {"resources.rollout.params.env=critic"});
    EXPECT_FALSE(wrong.ok()) << f;
    EXPECT_TRUE(has_diagnostic(wrong, "/resources/rollout/params/env",
                               "which does not provide an environment (agents, observation "
                               "layout, action space)"))
        << f << ":\n"
        << diagnostics_text(wrong);
  }
}

std::string pipeline_path(const std::string& file) {
  return std::string(MF_SOURCE_DIR) + "/pipelines/" + file;
}

// Found by the pipeline fuzzer: an int network parameter given 1e30 was refused, but the memory
// pass then sized the network from it anyway, converting the float to int64 out of range
// (undefined behaviour, caught by UBSan). A refused value is reported and nothing is sized from
// it, for every algorithm's network resource.
TEST(ShippedPipelines, AnOutOfRangeFloatForAnIntParameterIsOneDiagnosticAndNotSized) {
  struct Case {
    const char* file;
    const char* param;
  };
  for (const Case c : {Case{"mappo_smoke.json", "resources.actor.params.hidden"},
                       Case{"ippo_smoke.json", "resources.critic.params.layers"},
                       Case{"qmix_smoke.json", "resources.learner.params.embed"},
                       Case{"gacrl_smoke.json", "resources.actor.params.latent"}}) {
    for (const char* value : {"1e30", "-1e30"}) {
      LoadOptions options = shipped_options();
      options.max_memory = int64_t{1} << 30;
      Override o;
      ASSERT_TRUE(parse_override(std::string(c.param) + "=" + value, &o));
      options.sets.push_back(o);
      const LoadResult r =
          load_pipeline_file(pipeline_path(c.file), PipelineEnv::get().registry, options);
      std::string pointer = "/" + std::string(c.param);
      for (char& ch : pointer)
        if (ch == '.') ch = '/';
      // The bad value first; what follows from it (a shape symbol bound to that parameter)
      // may be reported too, but no estimate.
      ASSERT_FALSE(r.diagnostics.empty()) << c.file << " " << value;
      EXPECT_EQ(r.diagnostics[0].pointer, pointer) << diagnostics_text(r);
      EXPECT_NE(r.diagnostics[0].message.find("bad value for parameter"), std::string::npos)
          << diagnostics_text(r);
      for (const Diagnostic& d : r.diagnostics)
        EXPECT_EQ(d.message.find("memory limit"), std::string::npos) << diagnostics_text(r);
    }
  }
}

struct RunOutput {
  std::vector<std::string> columns;
  std::vector<double> rows;  // row-major
  int64_t num_rows = 0;
  StateDict state;  // every resource and stateful node
};

RunOutput run(const std::string& file, int threads, const std::vector<std::string>& sets = {}) {
  RunOutput out;
  LoadResult r = load_shipped(file, sets);
  EXPECT_TRUE(r.ok()) << diagnostics_text(r);
  if (!r.ok()) return out;
  RuntimeOptions ro;
  ro.threads = threads;
  auto rt = Runtime::create(r.pipeline, ro);
  EXPECT_TRUE(rt.ok()) << rt.status().message();
  if (!rt.ok()) return out;
  Status s = rt.value()->run_schedule();
  EXPECT_TRUE(s.ok()) << s.message();
  const EpisodeReporter* log = reporter(*rt.value());
  EXPECT_NE(log, nullptr);
  if (log == nullptr) return out;
  out.columns = log->columns();
  out.num_rows = log->num_rows();
  for (int64_t i = 0; i < log->num_rows(); ++i)
    out.rows.insert(out.rows.end(), log->row(i), log->row(i) + log->columns().size());
  EXPECT_TRUE(rt.value()->save_state(out.state).ok());
  return out;
}

// `b` logged the same episodes as `a`, bit for bit, and ended with the same tensors under the
// given key prefixes (all of them when none is given).
void expect_same_run(const RunOutput& a, const RunOutput& b, const std::string& what,
                     const std::vector<std::string>& prefixes = {}) {
  ASSERT_EQ(a.columns, b.columns) << what;
  ASSERT_EQ(a.num_rows, b.num_rows) << what;
  ASSERT_EQ(a.rows.size(), b.rows.size()) << what;
  EXPECT_EQ(std::memcmp(a.rows.data(), b.rows.data(), a.rows.size() * sizeof(double)), 0)
      << what << ": the episode logs differ";
  int tensors = 0;
  for (const auto& [key, t] : a.state.tensors) {
    bool wanted = prefixes.empty();
    for (const std::string& p : prefixes) wanted = wanted || key.rfind(p, 0) == 0;
    if (!wanted) continue;
    auto it = b.state.tensors.find(key);
    ASSERT_NE(it, b.state.tensors.end()) << what << ": " << key;
    EXPECT_TRUE(t.bitwise_equal(it->second)) << what << ": " << key;
    ++tensors;
  }
  EXPECT_GT(tensors, 0) << what;
}

void expect_thread_independent(const std::string& file, int64_t expected_rows,
                               const std::vector<std::string>& sets = {}) {
  RunOutput one = run(file, 1, sets);
  RunOutput two = run(file, 2, sets);
  ASSERT_EQ(one.num_rows, expected_rows) << file;
  // The trained networks too.
  expect_same_run(one, two, file + ", 1 and 2 threads", {"resources.actor.", "resources.critic."});
}

TEST(PpoSmoke, MappoLogsIdenticalEpisodesWithOneAndTwoThreads) {
  expect_thread_independent("mappo_smoke.json", 8 * 4);
}

TEST(PpoSmoke, IppoLogsIdenticalEpisodesWithOneAndTwoThreads) {
  expect_thread_independent("ippo_smoke.json", 8 * 4);
}

// Every SIMD target of the dispatched kernels (forced through the dispatch mask, simd::use)
// gives the same episode logs and trained networks: the kernels compute the same bits on every
// target. (Code outside the dispatched kernels is compiled once for the build's -march, so this
// is one binary's guarantee; docs/performance.md says what differs across builds.)
// Every SIMD target of the dispatched kernels (forced through the dispatch mask, simd::use)
// gives the same episode logs and state: the kernels compute the same bits on every target.
// (Code outside the dispatched kernels is compiled once for the build's -march, so this is one
// binary's guarantee; docs/performance.md says what differs across builds.)
void expect_simd_target_independent(const std::string& file, int64_t expected_rows,
                                    const std::vector<std::string>& sets = {}) {
  const std::vector<std::string> targets = nn::simd::available();
  ASSERT_GE(targets.size(), 1u);
  struct BestTargetAfterwards {  // also when an assertion ends the test early
    ~BestTargetAfterwards() { (void)nn::simd::use("best"); }
  } restore;
  ASSERT_TRUE(nn::simd::use(targets[0]).ok());
  const RunOutput best = run(file, 2, sets);
  ASSERT_EQ(best.num_rows, expected_rows) << file;
  for (size_t k = 1; k < targets.size(); ++k) {
    ASSERT_TRUE(nn::simd::use(targets[k]).ok()) << targets[k];
    expect_same_run(best, run(file, 2, sets), file + ": " + targets[0] + " and " + targets[k]);
  }
}

TEST(PpoSmoke, MappoLogsIdenticalEpisodesOnEverySimdTarget) {
  expect_simd_target_independent("mappo_smoke.json", 8 * 4);
}

TEST(PpoSmoke, IppoLogsIdenticalEpisodesOnEverySimdTarget) {
  expect_simd_target_independent("ippo_smoke.json", 8 * 4);
}

// The update in 4 fixed env blocks on the executor's threads (update_blocks): the same bits
// with 1 and 2 threads, for the actor and the critic.
const std::vector<std::string> kFourBlocks = {"resources.actor.params.update_blocks=4",
                                              "resources.critic.params.update_blocks=4"};

TEST(PpoSmoke, MappoInFourUpdateBlocksLogsIdenticalEpisodesWithOneAndTwoThreads) {
  expect_thread_independent("mappo_smoke.json", 8 * 4, kFourBlocks);
}

TEST(PpoSmoke, IppoInFourUpdateBlocksLogsIdenticalEpisodesWithOneAndTwoThreads) {
  expect_thread_independent("ippo_smoke.json", 8 * 4, kFourBlocks);
}

// Blocks are sets of whole envs: a count that does not divide the envs is refused at
// validation, naming the resource's parameter.
TEST(PpoSmoke, UpdateBlocksThatDoNotDivideTheEnvsAreRefused) {
  LoadOptions options = shipped_options();
  options.passes.push_back(train::check_opens);  // as every marlflow command loads
  Override o;
  ASSERT_TRUE(parse_override("resources.critic.params.update_blocks=3", &o));
  options.sets.push_back(o);
  const LoadResult r =
      load_pipeline_file(pipeline_path("mappo_smoke.json"), PipelineEnv::get().registry, options);
  EXPECT_FALSE(r.ok());
  bool named = false;
  for (const auto& d : r.diagnostics)
    named = named || (d.pointer.rfind("/resources/critic", 0) == 0 &&
                      d.message.find("parameter 'update_blocks' (3) must divide the env's envs "
                                     "(8)") != std::string::npos);
  EXPECT_TRUE(named) << diagnostics_text(r);
}

// The actor's `agent_id` (EPyMARL's obs_agent_id): a one-hot agent id appended to the actor's
// observation widens its first layer by N inputs (3 x 64 weights here); with both networks'
// ids on (IPPO) the run is still the same bits with 1 and 2 threads.
int64_t actor_scalars(const std::vector<std::string>& sets) {
  LoadResult r = load_shipped("mappo_smoke.json", sets);
  EXPECT_TRUE(r.ok()) << diagnostics_text(r);
  if (!r.ok()) return -1;
  auto rt = Runtime::create(r.pipeline);
  EXPECT_TRUE(rt.ok()) << rt.status().message();
  if (!rt.ok()) return -1;
  StateDict state;
  EXPECT_TRUE(rt.value()->resource("actor")->save_state(state).ok());
  int64_t n = 0;
  for (const auto& [key, t] : state.tensors)
    if (key.rfind("params/", 0) == 0) n += t.numel();
  return n;
}

TEST(PpoSmoke, ActorAgentIdWidensTheActorInputByTheAgentCount) {
  const int64_t plain = actor_scalars({});
  EXPECT_EQ(actor_scalars({"resources.actor.params.agent_id=true"}), plain + 3 * 64);
  const std::vector<std::string> ids = {"resources.actor.params.agent_id=true",
                                        "resources.critic.params.agent_id=true"};
  expect_thread_independent("ippo_smoke.json", 8 * 4, ids);
  RunOutput with = run("ippo_smoke.json", 1, ids), without = run("ippo_smoke.json", 1);
  ASSERT_EQ(with.rows.size(), without.rows.size());
  EXPECT_NE(std::memcmp(with.rows.data(), without.rows.data(), with.rows.size() * sizeof(double)),
            0);  // the ids reach the networks
}

// The actor's entity encoder (`encoder`: "entity", docs/learning.md section 11): the encoder's
// per-entity layers (6 -> 64 -> 64) and mu (64 -> 16) replace the MLP's flat input, which now
// reads mu and the agent id (19 instead of 21 inputs). Its runs are the same bits with 1 and 2
// threads, in one tape and in four update blocks, and on every SIMD target; and it is not the
// MLP's run.
const std::vector<std::string> kEntityActor = {"resources.actor.params.encoder=\"entity\""};

TEST(PpoSmoke, EntityActorReplacesTheFlatInputByTheEncoder) {
  const int64_t encoder = (6 * 64 + 64) + (64 * 64 + 64) + (64 * 16 + 16);
  EXPECT_EQ(actor_scalars(kEntityActor), actor_scalars({}) - 2 * 64 + encoder);
  RunOutput entity = run("mappo_smoke.json", 1, kEntityActor), mlp = run("mappo_smoke.json", 1);
  ASSERT_EQ(entity.rows.size(), mlp.rows.size());
  EXPECT_NE(std::memcmp(entity.rows.data(), mlp.rows.data(), mlp.rows.size() * sizeof(double)), 0);
}

TEST(PpoSmoke, EntityActorLogsIdenticalEpisodesWithOneAndTwoThreadsAndOnEverySimdTarget) {
  expect_thread_independent("mappo_smoke.json", 8 * 4, kEntityActor);
  std::vector<std::string> blocks = kEntityActor;
  blocks.insert(blocks.end(), kFourBlocks.begin(), kFourBlocks.end());
  expect_thread_independent("ippo_smoke.json", 8 * 4, blocks);
  expect_simd_target_independent("mappo_smoke.json", 8 * 4, kEntityActor);
}

TEST(PpoSmoke, TrainingChangesTheActor) {
  LoadResult r = load_shipped("mappo_smoke.json");
  ASSERT_TRUE(r.ok()) << diagnostics_text(r);
  auto rt = Runtime::create(r.pipeline);
  ASSERT_TRUE(rt.ok()) << rt.status().message();
  StateDict before, after;
  ASSERT_TRUE(rt.value()->resource("actor")->save_state(before).ok());
  ASSERT_TRUE(rt.value()->run_schedule().ok());
  ASSERT_TRUE(rt.value()->resource("actor")->save_state(after).ok());
  int changed = 0;
  for (const auto& [key, t] : before.tensors)
    if (key.rfind("params/", 0) == 0 && !t.bitwise_equal(after.tensors.at(key))) ++changed;
  EXPECT_GT(changed, 0);
}

}  // namespace
}  // namespace mf::test
