// env.simple_spread publishes its shape (mf.env_shape): the observation layout is checked
// against what SimpleSpread::observe_rows actually writes for known positions, segment by
// segment, for several agent counts; widths, episode length and action spaces follow the params.
#include "graph/env_shape.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

#include "operators/env/env_ops.h"
#include "tests/operators/env/ops/ops_test_util.h"

namespace mf {
namespace {

using nlohmann::json;

struct OpenedEnv {
  json params;
  SimpleSpreadResource resource;
  Status status;
};

// Opens a resource the way the runtime does (resolved params, no dependencies).
void open_env(OpenedEnv& e, int agents, int envs, bool continuous = false) {
  e.params = {{"agents", agents},
              {"envs", envs},
              {"max_cycles", 17},
              {"local_ratio", 0.5},
              {"continuous", continuous}};
  ResourceContext ctx;
  ctx.name = "env";
  ctx.type_key = "env.simple_spread";
  ctx.params = &e.params;
  e.status = e.resource.open(ctx);
}

// Distinct, known values per entity of env row `env`.
double agent_x(int env, int j) {
  return 0.11 * (j + 1) + env;
}
double agent_y(int env, int j) {
  return -0.07 * (j + 2) - 0.5 * env;
}
double vel_x(int env, int j) {
  return 0.013 * (j + 1) + 0.1 * env;
}
double vel_y(int env, int j) {
  return -0.029 * (j + 3);
}
double mark_x(int env, int k) {
  return 0.61 - 0.13 * k + 0.25 * env;
}
double mark_y(int env, int k) {
  return 0.37 + 0.047 * k;
}

class EnvShapeLayout : public ::testing::TestWithParam<int> {};

TEST_P(EnvShapeLayout, SegmentsMatchWhatObserveWrites) {
  const int n = GetParam();
  const int envs = 2;
  OpenedEnv e;
  open_env(e, n, envs);
  ASSERT_TRUE(e.status.ok()) << e.status.message();
  const EnvShape* shape = interface_cast<EnvShape>(static_cast<const Resource*>(&e.resource));
  ASSERT_NE(shape, nullptr);
  EXPECT_EQ(shape->check(), "");
  EXPECT_EQ(shape->agents, n);
  EXPECT_EQ(shape->envs, envs);
  EXPECT_EQ(shape->episode_length, 17);
  EXPECT_EQ(shape->state_width, n * shape->obs_width);
  ASSERT_EQ(shape->obs_layout.size(), 5u);

  env::SimpleSpread& sim = e.resource.env();
  for (int env = 0; env < envs; ++env) {
    std::vector<double> pos(2 * n), vel(2 * n), marks(2 * n);
    for (int j = 0; j < n; ++j) {
      pos[2 * j] = agent_x(env, j);
      pos[2 * j + 1] = agent_y(env, j);
      vel[2 * j] = vel_x(env, j);
      vel[2 * j + 1] = vel_y(env, j);
      marks[2 * j] = mark_x(env, j);
      marks[2 * j + 1] = mark_y(env, j);
    }
    sim.set_state(env, pos.data(), vel.data(), marks.data());
  }
  // NaN everywhere, one extra row of sentinel: observe must write exactly obs_width per agent.
  const size_t width = static_cast<size_t>(shape->obs_width);
  std::vector<float> obs((static_cast<size_t>(envs * n) + 1) * width,
                         std::numeric_limits<float>::quiet_NaN());
  sim.observe_rows(0, envs, obs.data());
  for (size_t q = 0; q < static_cast<size_t>(envs * n) * width; ++q)
    ASSERT_FALSE(std::isnan(obs[q])) << "float " << q << " is not covered by observe";
  for (size_t q = static_cast<size_t>(envs * n) * width; q < obs.size(); ++q)
    ASSERT_TRUE(std::isnan(obs[q])) << "observe wrote past the declared width";

  auto f = [](double v) { return static_cast<float>(v); };
  for (int env = 0; env < envs; ++env) {
    for (int i = 0; i < n; ++i) {
      const float* row = obs.data() + (static_cast<size_t>(env * n + i)) * width;
      const double xi = agent_x(env, i), yi = agent_y(env, i);
      for (const ObsSegment& s : shape->obs_layout) {
        SCOPED_TRACE(std::string(obs_segment_kind_name(s.kind)) + " of agent " + std::to_string(i) +
                     ", env " + std::to_string(env));
        ASSERT_EQ(s.width, 2);
        for (int c = 0; c < s.count; ++c) {
          const float* at = row + s.offset + c * s.width;
          float ex = 0, ey = 0;
          switch (s.kind) {
            case ObsSegmentKind::kOwnVelocity:
              ex = f(vel_x(env, i)), ey = f(vel_y(env, i));
              break;
            case ObsSegmentKind::kOwnPosition:
              ex = f(xi), ey = f(yi);
              break;
            case ObsSegmentKind::kLandmarkOffset:
              ex = f(mark_x(env, c) - xi), ey = f(mark_y(env, c) - yi);
              break;
            case ObsSegmentKind::kOtherAgentOffset: {
              const int j = c < i ? c : c + 1;  // other agents in index order, i skipped
              ex = f(agent_x(env, j) - xi), ey = f(agent_y(env, j) - yi);
              break;
            }
            case ObsSegmentKind::kCommunication:
              ex = 0, ey = 0;  // simple_spread's agents are silent
              break;
          }
          EXPECT_EQ(at[0], ex) << "entry " << c;
          EXPECT_EQ(at[1], ey) << "entry " << c;
        }
      }
    }
  }
  // Counts per kind.
  EXPECT_EQ(shape->find_segment(ObsSegmentKind::kLandmarkOffset)->count, n);
  EXPECT_EQ(shape->find_segment(ObsSegmentKind::kOtherAgentOffset)->count, n - 1);
  EXPECT_EQ(shape->find_segment(ObsSegmentKind::kCommunication)->count, n - 1);
}

INSTANTIATE_TEST_SUITE_P(Agents, EnvShapeLayout, ::testing::Values(1, 2, 3, 5));

TEST(EnvShape, ActionSpaceFollowsContinuous) {
  OpenedEnv discrete, continuous;
  open_env(discrete, 3, 1, false);
  open_env(continuous, 3, 1, true);
  ASSERT_TRUE(discrete.status.ok() && continuous.status.ok());
  const EnvShape& d = discrete.resource.shape();
  const EnvShape& c = continuous.resource.shape();
  EXPECT_EQ(d.action.kind, ActionKind::kDiscrete);
  EXPECT_EQ(d.action.actions, 5);
  EXPECT_EQ(c.action.kind, ActionKind::kContinuous);
  EXPECT_EQ(c.action.dim, 5);
  EXPECT_EQ(c.action.low, 0.0f);
  EXPECT_EQ(c.action.high, 1.0f);
  EXPECT_EQ(c.check(), "");
}

TEST(EnvShape, ContractProvidesTheShapeAndCounters) {
  const ResourceEntry* e = testing::ops_registry().find_resource("env.simple_spread");
  ASSERT_NE(e, nullptr);
  EXPECT_TRUE(e->contract.provides_capability("mf.env_shape"));
  EXPECT_TRUE(e->contract.provides_capability("mf.counter_source"));
  SimpleSpreadResource closed;
  EXPECT_EQ(closed.find_interface(EnvShape::kInterfaceId), nullptr);  // not open: no shape yet
  EXPECT_EQ(closed.find_interface("mf.nothing"), nullptr);
  EXPECT_NE(interface_cast<CounterSource>(static_cast<const Resource*>(&closed)), nullptr);
}

TEST(EnvShape, CheckNamesAGap) {
  OpenedEnv e;
  open_env(e, 3, 1);
  ASSERT_TRUE(e.status.ok());
  EnvShape s = e.resource.shape();
  s.obs_layout[2].offset += 1;
  EXPECT_NE(s.check().find("landmark_offset starts at 5, expected 4"), std::string::npos)
      << s.check();
}

}  // namespace
}  // namespace mf
