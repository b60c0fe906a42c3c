#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "base/happens_before.h"
#include "graph/core/core_ops.h"
#include "graph/testing/harness.h"
#include "graph/testing/testing_ops.h"
#include "operators/rl/running_norm.h"
#include "plugins/kit/kit.h"
#include "plugins/kit/on_policy.h"

namespace mf::kit {
namespace {

// An env resource that only provides its shape.
class FakeEnv : public Resource {
 public:
  FakeEnv() {
    shape.agents = 2;
    shape.envs = 3;
    shape.episode_length = 4;
    shape.obs_width = 6;
    shape.state_width = 12;
    shape.action.actions = 5;
  }
  const void* find_interface(std::string_view id) const override {
    return id == EnvShape::kInterfaceId ? &shape : nullptr;
  }
  EnvShape shape;
};

ResourceContext context_on(const FakeEnv& env, const nlohmann::json& params) {
  ResourceContext ctx;
  ctx.name = "net";
  ctx.type_key = "test.net";
  ctx.params = &params;
  ctx.seed = 7;
  ctx.dependencies = {BoundDependency{"env", std::string(EnvShape::kInterfaceId), "env", &env}};
  return ctx;
}

// A network resource whose "network" is one saved scalar.
class TinyNet : public NetworkResource {
 public:
  float weight = 0.0f;
  int loads = 0;

 protected:
  Status open_network(const ResourceContext&) override {
    weight = static_cast<float>(init_seed());
    return Status();
  }
  void save_network(StateDict& out) const override { out.scalars["w"] = weight; }
  Status load_network(const StateDict& in) override {
    ++loads;
    weight = static_cast<float>(in.scalars.at("w"));
    return Status();
  }
};

nlohmann::json net_params(double lr, double lr_final, int64_t decay) {
  return {{"env", "env"},
          {"lr", lr},
          {"lr_final", lr_final},
          {"lr_decay_episodes", decay},
          {"seed_offset", 3}};
}

TEST(PluginKit, EnvShapeComesFromTheDependency) {
  FakeEnv env;
  const nlohmann::json p = net_params(1e-3, 0, 0);
  auto s = env_shape(context_on(env, p));
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s.value().agents, 2);
  EXPECT_EQ(s.value().obs_width, 6);
  ResourceContext none = context_on(env, p);
  none.dependencies.clear();
  EXPECT_FALSE(env_shape(none).ok());
  env.shape.action.kind = ActionKind::kContinuous;
  EXPECT_FALSE(require_discrete_actions(context_on(env, p), env.shape).ok());
}

TEST(PluginKit, NetworkParamsKeepTheirNamesAndDefaults) {
  const auto ps = NetworkResource::network_params("actor");
  std::vector<std::string> names;
  for (const auto& p : ps) names.push_back(p.name);
  EXPECT_EQ(names, (std::vector<std::string>{"env", "hidden", "layers", "lr", "lr_final",
                                             "lr_decay_episodes", "max_grad_norm", "seed_offset"}));
  EXPECT_EQ(ps[3].default_value, 7e-4);
  EXPECT_EQ(ps[3].doc, "Adam learning rate of the actor");
  const ResourceContract rc = NetworkResource::contract("t.net", "doc", "actor", {}, {"x.y"});
  ASSERT_EQ(rc.dependencies.size(), 1u);
  EXPECT_EQ(rc.dependencies[0].capability, EnvShape::kInterfaceId);
  EXPECT_TRUE(rc.provides_capability(CounterSource::kInterfaceId));
  EXPECT_TRUE(rc.provides_capability("x.y"));
}

TEST(PluginKit, LearningRateFollowsTheLinearScheduleBitwise) {
  FakeEnv env;
  const nlohmann::json p = net_params(7e-4, 1e-5, 300);
  TinyNet net;
  ASSERT_TRUE(net.open(context_on(env, p)).ok());
  EXPECT_EQ(net.init_seed(), 10u);  // seed 7 + seed_offset 3
  for (int64_t e : {0, 1, 17, 150, 299, 300, 301, 100000}) {
    // The formula the PPO plugin used before the kit, bit for bit.
    const double f = std::min(1.0, static_cast<double>(e) / 300.0);
    const double expected = 7e-4 + (1e-5 - 7e-4) * f;
    EXPECT_EQ(net.lr_at(e), expected) << "episode " << e;
  }
  TinyNet constant;
  const nlohmann::json q = net_params(5e-4, 1e-5, 0);
  ASSERT_TRUE(constant.open(context_on(env, q)).ok());
  EXPECT_EQ(constant.lr_at(0), 5e-4);
  EXPECT_EQ(constant.lr_at(1000000), 5e-4);
}

TEST(PluginKit, CounterAndNetworkStateRoundTrip) {
  FakeEnv env;
  const nlohmann::json p = net_params(1e-3, 0, 0);
  TinyNet a;
  ASSERT_TRUE(a.open(context_on(env, p)).ok());
  a.weight = 2.5f;
  a.count_gradient_steps(41);
  a.count_gradient_steps(1);
  StateDict d;
  ASSERT_TRUE(a.save_state(d).ok());
  EXPECT_EQ(d.ints.at("gradient_steps"), 42);

  TinyNet b;
  ASSERT_TRUE(b.open(context_on(env, p)).ok());
  ASSERT_TRUE(b.load_state(d).ok());
  EXPECT_EQ(b.weight, 2.5f);
  const CounterSource* counters = interface_cast<CounterSource>(&b);
  ASSERT_NE(counters, nullptr);
  std::map<std::string, int64_t> c;
  counters->add_counters(c);
  EXPECT_EQ(c.at("gradient_steps"), 42);
  TinyNet closed;
  EXPECT_FALSE(closed.save_state(d).ok());
}

TEST(PluginKit, AnotherVariantKeepsTheFreshNetworkButTheCounter) {
  FakeEnv env;
  const nlohmann::json p = net_params(1e-3, 0, 0);
  TinyNet a;
  ASSERT_TRUE(a.open(context_on(env, p)).ok());
  a.set_variant("critic_kind", "independent", "critic");
  a.weight = 9.0f;
  a.count_gradient_steps(5);
  StateDict d;
  ASSERT_TRUE(a.save_state(d).ok());
  EXPECT_EQ(d.strings.at("critic_kind"), "independent");

  TinyNet b;
  ASSERT_TRUE(b.open(context_on(env, p)).ok());
  b.set_variant("critic_kind", "centralised", "critic");
  const float fresh = b.weight;
  ASSERT_TRUE(b.load_state(d).ok());
  EXPECT_EQ(b.loads, 0);
  EXPECT_EQ(b.weight, fresh);
  EXPECT_EQ(b.gradient_steps(), 5);
}

TEST(PluginKit, BlockWorkspacesOnePerFixedBlockWarmedAtFullSize) {
  BlockWorkspaces<std::vector<float>> ws;
  std::vector<int64_t> warmed;
  ws.open(10, 4, [&](std::vector<float>& w, int64_t rows) {
    w.resize(static_cast<size_t>(rows));
    warmed.push_back(rows);
  });
  EXPECT_EQ(ws.count(), 3u);  // rows [0,4) [4,8) [8,10)
  EXPECT_EQ(ws.block_rows(), 4);
  EXPECT_EQ(warmed, (std::vector<int64_t>{4, 4, 4}));
  EXPECT_NE(ws[0].data(), ws[1].data());
  // Fewer rows than a block: one workspace of the row count.
  warmed.clear();
  ws.open(3, 256, [&](std::vector<float>& w, int64_t rows) {
    w.resize(static_cast<size_t>(rows));
    warmed.push_back(rows);
  });
  EXPECT_EQ(ws.count(), 1u);
  EXPECT_EQ(warmed, (std::vector<int64_t>{3}));
}

// A network object with operators/ppo's state convention, owned through NetworkOf.
struct OneWeight {
  explicit OneWeight(float w) : weight(w) {}
  void save_state(StateDict& out, std::string_view prefix) const {
    out.scalars[std::string(prefix) + "w"] = weight;
  }
  Status load_state(const StateDict& in, std::string_view prefix) {
    weight = static_cast<float>(in.scalars.at(std::string(prefix) + "w"));
    return Status();
  }
  float weight;
};

class OwnsOne : public NetworkOf<OneWeight> {
 protected:
  Status open_network(const ResourceContext&) override {
    make_net(static_cast<float>(init_seed()));
    return Status();
  }
};

TEST(PluginKit, NetworkOfSavesAndLoadsItsNetworkBesideTheCounter) {
  FakeEnv env;
  const nlohmann::json p = net_params(1e-3, 0, 0);
  OwnsOne a;
  ASSERT_TRUE(a.open(context_on(env, p)).ok());
  EXPECT_EQ(a.net().weight, 10.0f);  // built in open_network from the init seed
  a.net().weight = 2.5f;
  a.count_gradient_steps(3);
  StateDict d;
  ASSERT_TRUE(a.save_state(d).ok());
  EXPECT_EQ(d.scalars.at("w"), 2.5);
  EXPECT_EQ(d.ints.at("gradient_steps"), 3);
  OwnsOne b;
  ASSERT_TRUE(b.open(context_on(env, p)).ok());
  ASSERT_TRUE(b.load_state(d).ok());
  EXPECT_EQ(b.net().weight, 2.5f);
  EXPECT_EQ(b.gradient_steps(), 3);
}

// An operator on AgentRows over [E, 2, 12] observations: each agent row's output is its block's
// env range (100 * (10 * begin + end)) plus the size its block's workspace was warmed to.
std::vector<int> rows_warmed;
class RowsProbe : public Operator {
 public:
  static constexpr In kObs = In::f32(0, "obs", "E, N, 6*N", "observations");
  static constexpr Out kOut = Out::f32(0, "out", "E, N", "per agent row");
  Status open(OpenContext& ctx) override {
    EnvShape env;
    env.agents = 2;
    env.obs_width = 12;
    return rows_.open(ctx, env, kObs, 3, [&](std::vector<float>& ws, int n) {
      ws.assign(static_cast<size_t>(n) * 3, 0.0f);  // n rows of the input width
      rows_warmed.push_back(n);
    });
  }
  Status process(ProcessContext& ctx) override {
    auto b = rows_.block(ctx);
    if (!b.ok()) return b.status();
    for (int r = b->begin; r < b->end; ++r)
      ctx.out(kOut).f32()[r] =
          static_cast<float>(100 * (10 * b->env_begin + b->env_end) + b->ws->size());
    return Status();
  }

 private:
  AgentRows<std::vector<float>> rows_;
};

Registry& rows_registry() {
  static Registry* reg = [] {
    auto* r = new Registry();
    (void)register_core_operators(*r);
    (void)testing::register_testing_operators(*r);
    (void)r->add_operator(ContractBuilder("kit_test.rows", "AgentRows probe")
                              .inputs({RowsProbe::kObs})
                              .outputs({RowsProbe::kOut})
                              .shardable(),
                          operator_factory_of<RowsProbe>());
    return r;
  }();
  return *reg;
}

TEST(PluginKit, AgentRowsBindsTheEnvAndHandsEachBlockItsRowsAndWarmedWorkspace) {
  for (int threads : {1, 2}) {
    rows_warmed.clear();
    testing::OperatorHarness h("kit_test.rows", nlohmann::json::object(), &rows_registry());
    h.input("obs", Tensor(DType::kF32, Shape{5, 2, 12})).block_rows(2).threads(threads);
    Status st = h.run();
    ASSERT_TRUE(st.ok()) << st.message();
    EXPECT_EQ(rows_warmed, (std::vector<int>{4, 4, 4}));  // 3 blocks of 2 envs x 2 agents
    const float* out = h.output("out").f32();
    const std::vector<float> expected = {212, 212, 212, 212, 2412, 2412, 2412, 2412, 4512, 4512};
    for (int r = 0; r < 10; ++r) EXPECT_EQ(out[r], expected[static_cast<size_t>(r)]) << r;
  }
  // N must be the env's agent count.
  testing::OperatorHarness bad("kit_test.rows", nlohmann::json::object(), &rows_registry());
  bad.input("obs", Tensor(DType::kF32, Shape{5, 3, 18}));
  Status st = bad.run();
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("inputs have N = 3 agents, the env has 2"), std::string::npos)
      << st.message();
}

// A loss over 64 rows whose per-row gradients differ in magnitude by many orders, so float
// sums depend on their order: per-block sums added in block order give one fixed answer.
float row_grad(int row, int k) {
  return (row % 3 == 0 ? 1e7f : 1.0f) * static_cast<float>(1 + ((row * 7 + k) % 5)) * 0.1f;
}

void block_gradient(int block, int block_rows, nn::GradBuffer<float>& g, size_t n) {
  for (int r = block * block_rows; r < (block + 1) * block_rows; ++r)
    for (size_t k = 0; k < n; ++k) g.data()[k] += row_grad(r, static_cast<int>(k));
}

TEST(PluginKit, ShardedGradientsSumInBlockOrderWhateverThreadComputedThem) {
  nn::ParamStore<float> store;
  store.add("w", 3, 1);
  const size_t n = store.size();
  constexpr int kBlocks = 8, kBlockRows = 8;
  // The reference: block sums, then blocks added 0, 1, ..., 7.
  std::vector<float> reference(n, 0.0f);
  for (int b = 0; b < kBlocks; ++b) {
    std::vector<float> part(n, 0.0f);
    for (int r = b * kBlockRows; r < (b + 1) * kBlockRows; ++r)
      for (size_t k = 0; k < n; ++k) part[k] += row_grad(r, static_cast<int>(k));
    for (size_t k = 0; k < n; ++k) reference[k] += part[k];
  }

  auto run = [&](int threads, bool reversed) {
    ShardedGradients<float> sg;
    sg.open(store, kBlocks);
    sg.zero();
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t)
      pool.emplace_back([&, t] {
        for (int i = t; i < kBlocks; i += threads) {
          const int b = reversed ? kBlocks - 1 - i : i;
          block_gradient(b, kBlockRows, sg.block(static_cast<size_t>(b)), n);
        }
      });
    for (auto& th : pool) th.join();
    sg.reduce_into(store);
    return std::vector<float>(store.grads(), store.grads() + n);
  };
  const std::vector<float> one = run(1, false);
  EXPECT_EQ(std::memcmp(one.data(), reference.data(), n * sizeof(float)), 0);
  EXPECT_EQ(run(2, false), one);
  EXPECT_EQ(run(2, true), one);
  EXPECT_EQ(run(3, true), one);

  // The order matters: summing rows straight through (no blocks) gives other bits, so the test
  // would catch a reduction that ignored the block order.
  std::vector<float> flat(n, 0.0f);
  for (int r = 0; r < kBlocks * kBlockRows; ++r)
    for (size_t k = 0; k < n; ++k) flat[k] += row_grad(r, static_cast<int>(k));
  EXPECT_NE(flat, one);
}

// A critic that provides a value normaliser, and one that does not.
class NormCritic : public Resource, public ValueNormSource {
 public:
  NormCritic() : norm(1) {
    const float v[] = {3.0f, 5.0f, 10.0f, -2.0f};
    norm.update(v, 4);
  }
  const rl::RunningNorm* value_norm() const override { return &norm; }
  const void* find_interface(std::string_view id) const override {
    return id == kInterfaceId ? static_cast<const ValueNormSource*>(this) : nullptr;
  }
  rl::RunningNorm norm;
};
class PlainCritic : public Resource {};

void fill(RolloutResource& ro, bool truncate_last) {
  ASSERT_TRUE(ro.configure(6, 12).ok());
  const int rows = ro.envs() * ro.agents();
  for (int t = 0; t < 4; ++t) {
    auto step = ro.begin_step("test", t);
    ASSERT_TRUE(step.ok()) << step.status().message();
    std::vector<int32_t> actions(static_cast<size_t>(rows), 1);
    std::vector<float> logp(static_cast<size_t>(rows), -1.0f), values(static_cast<size_t>(rows)),
        rewards(static_cast<size_t>(rows));
    for (int r = 0; r < rows; ++r) {
      values[static_cast<size_t>(r)] = 0.1f * static_cast<float>(r + t);
      rewards[static_cast<size_t>(r)] = static_cast<float>((r * 3 + t) % 4) - 1.5f;
    }
    std::vector<int32_t> trunc(static_cast<size_t>(ro.envs()), truncate_last && t == 3 ? 1 : 0);
    ro.store_step(step.value(), actions.data(), logp.data(), values.data(), rewards.data(),
                  trunc.data());
  }
}

std::vector<float> advantages_with(const Resource* critic, const rl::RunningNorm* direct) {
  FakeEnv env;
  const nlohmann::json p = {
      {"env", "env"}, {"gamma", 0.9}, {"gae_lambda", 0.8}, {"normalize_advantages", false}};
  RolloutResource ro;
  EXPECT_TRUE(ro.open(context_on(env, p)).ok());
  fill(ro, true);
  const std::vector<float> next = {0.5f, -0.5f, 1.0f, 2.0f, 0.0f, 3.0f};
  EXPECT_TRUE(compute_advantages("test", ro, next.data(), critic).ok());
  std::vector<float> got(ro.buffer().advantages(),
                         ro.buffer().advantages() + ro.buffer().config().rows() * 4);
  // The same rollout through the buffer directly with the expected normaliser.
  RolloutResource ref;
  EXPECT_TRUE(ref.open(context_on(env, p)).ok());
  fill(ref, true);
  rl::RolloutBuffer& b = ref.buffer();
  for (int r = 0; r < 6; ++r) b.truncation_values(3)[r] = next[static_cast<size_t>(r)];
  b.compute_advantages(0.9f, 0.8f, direct);
  const std::vector<float> want(b.advantages(), b.advantages() + b.config().rows() * 4);
  EXPECT_EQ(got, want);
  return got;
}

TEST(PluginKit, AdvantagesReachTheValueNormaliserThroughTheInterface) {
  NormCritic norm_critic;
  PlainCritic plain;
  EXPECT_EQ(value_norm_of(&norm_critic), &norm_critic.norm);
  EXPECT_EQ(value_norm_of(&plain), nullptr);
  const std::vector<float> with = advantages_with(&norm_critic, &norm_critic.norm);
  const std::vector<float> without = advantages_with(&plain, nullptr);
  EXPECT_NE(with, without);  // the normaliser was really used
}

TEST(PluginKit, RolloutRefusesMoreStepsThanAnEpisodeAndEmptyAdvantages) {
  FakeEnv env;
  const nlohmann::json p = {
      {"env", "env"}, {"gamma", 0.9}, {"gae_lambda", 0.8}, {"normalize_advantages", true}};
  RolloutResource ro;
  ASSERT_TRUE(ro.open(context_on(env, p)).ok());
  ASSERT_TRUE(ro.configure(6, 12).ok());
  std::vector<float> next(6, 0.0f);
  EXPECT_FALSE(compute_advantages("test", ro, next.data(), nullptr).ok());
  fill(ro, false);
  auto more = ro.begin_step("node x", 4);
  ASSERT_FALSE(more.ok());
  EXPECT_NE(more.status().message().find("is full"), std::string::npos);
  EXPECT_FALSE(ro.check_dims("node x", 3, 3).ok());
  EXPECT_TRUE(ro.check_dims("node x", 3, 2).ok());
}

// Every block runs exactly once, on one thread or two, and inside a 2-thread arena both threads
// can take blocks.
TEST(PluginKit, ForEachBlockRunsEveryBlockOnceOnTheArenasThreads) {
  for (int threads : {1, 2}) {
    std::vector<int> runs(37, 0);
    std::vector<int> thread_of(37, -1);
    tbb::task_arena arena(threads);
    arena.execute([&] {
      for_each_block(37, [&](int k) {
        ++runs[static_cast<size_t>(k)];
        thread_of[static_cast<size_t>(k)] = tbb::this_task_arena::current_thread_index();
      });
    });
    for (int k = 0; k < 37; ++k) EXPECT_EQ(runs[static_cast<size_t>(k)], 1) << k;
    for (int t : thread_of) EXPECT_LT(t, threads);
  }
}

// The kit's happens-before annotations (base/happens_before.h) order the caller before the blocks
// and the blocks before the join, never one block before another: blocks that write the same
// bytes are a race ThreadSanitizer must report. Outside a TSan build the test is skipped.
TEST(PluginKitUnderTsan, BlocksWritingTheSameBytesAreReported) {
#ifndef MF_UNDER_TSAN
  GTEST_SKIP() << "only under ThreadSanitizer (the tsan preset)";
#else
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        int last = -1;
        tbb::task_arena arena(2);
        arena.execute([&] {
          for_each_block(16, [&](int k) {
            std::this_thread::sleep_for(std::chrono::milliseconds(2));  // both threads take blocks
            last = k;                                                   // the race
          });
        });
        std::exit(last >= 0 ? 0 : 3);
      },
      ::testing::ExitedWithCode(66), "ThreadSanitizer: data race");
#endif
}

}  // namespace
}  // namespace mf::kit
