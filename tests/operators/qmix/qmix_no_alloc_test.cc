// A QMIX gradient step and epsilon-greedy acting allocate nothing once a batch of the same size
// has been seen (MLP, entity and GRU agents): a counting global operator new brackets them.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "operators/qmix/qmix.h"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// GCC's -Wmismatched-new-delete misfires on a replaced global operator new/delete pair.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop

namespace mf::qmix {
namespace {

// T steps of B episodes, time-major (for the MLP: T * B transitions, next obs B rows on).
struct Data {
  Data(const QmixConfig& c, int T, int B)
      : obs(static_cast<size_t>(T + 1) * B * c.agents * c.obs_dim),
        rewards(static_cast<size_t>(T) * B * c.agents, -0.5f),
        terminated(static_cast<size_t>(T) * B, 0.0f),
        actions(static_cast<size_t>(T) * B * c.agents) {
    const auto key = rng::StreamKey::make(1, 2, 3, 4);
    for (size_t i = 0; i < obs.size(); ++i) obs[i] = static_cast<float>(key.uniform(i, 0, 0) - 0.5);
    for (size_t i = 0; i < actions.size(); ++i)
      actions[i] = static_cast<int32_t>(i % static_cast<size_t>(c.actions));
    view.rows = T * B;
    view.steps = T;
    view.episodes = B;
    view.obs = obs.data();
    view.next_obs = obs.data() + static_cast<size_t>(B) * c.agents * c.obs_dim;
    view.actions = actions.data();
    view.rewards = rewards.data();
    view.terminated = terminated.data();
  }
  std::vector<float> obs, rewards, terminated;
  std::vector<int32_t> actions;
  BatchView view;
};

void expect_steps_allocate_nothing(bool recurrent, bool entity = false) {
  QmixConfig c;
  c.agents = 3;
  c.obs_dim = 18;
  c.actions = 5;
  c.recurrent = recurrent;
  if (entity) {  // simple_spread's N = 3 row: velocity, position, 3 landmarks, 2 agents
    gacrl::EntityTrunk t;
    t.layout.obs_width = 18;
    t.layout.segments = {{0, 1, 0}, {2, 1, 1}, {4, 3, 2}, {10, 2, 3}};
    t.encoder.vae = false;
    c.entities = t;
  }
  c.target_update_every = 2;  // target copies inside the measured steps
  Qmix q(c, 1);
  Data d(c, 5, 8);
  const int rows = 8 * 3;
  std::vector<float> in(static_cast<size_t>(rows) * c.input_dim()),
      h(static_cast<size_t>(rows) * c.hidden);
  std::vector<int32_t> acts(rows);
  ActWorkspace ws;
  auto step = [&] {
    q.begin_batch(d.view);
    for (int k = 0; k < q.blocks(); ++k) q.compute_block(k);
    (void)q.apply();
    q.build_inputs(d.obs.data(), rows, in.data());
    q.act_rows(0, rows, in.data(), 0.3, rng::StreamKey::make(1, 1, 1, 1), acts.data(), ws,
               recurrent ? h.data() : nullptr);
  };
  step();  // the first batch of this size sizes every buffer and tape
  step();
  const long before = g_allocations.load();
  for (int s = 0; s < 5; ++s) step();
  EXPECT_EQ(g_allocations.load() - before, 0) << (recurrent ? "gru" : entity ? "entity" : "mlp");
}

TEST(QmixNoAllocation, MlpGradientStepsAndActing) {
  expect_steps_allocate_nothing(false);
}
TEST(QmixNoAllocation, EntityAgentGradientStepsAndActing) {
  expect_steps_allocate_nothing(false, true);
}

TEST(QmixNoAllocation, GruGradientStepsAndActing) {
  expect_steps_allocate_nothing(true);
}

}  // namespace
}  // namespace mf::qmix
