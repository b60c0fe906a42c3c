#include "operators/policy/policy_ops.h"

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "operators/env/env_ops.h"
#include "operators/policy/oracle_policy.h"
#include "operators/policy/random_policy.h"

namespace mf {

namespace {

// Both policies stand where a learned one reads observations and writes actions.
constexpr In kObs = In::f32(0, "obs", "E, N, 6*N",
                            "observations (not used: lets the policy stand where a learned one "
                            "reads them and orders it after env.observe)")
                        .optional();
constexpr Out kActions = Out::i32(0, "actions", "E, N", "discrete actions 0..4");

ShapeBinder env_shapes() {
  return bind_from_resource("env", {{"E", "envs"}, {"N", "agents"}});
}

class RandomOp : public Operator {
 public:
  static constexpr Param<int64_t> kSeedOffset =
      int_param("seed_offset", 0, "added to the pipeline seed").range(0, 1e15);
  static constexpr Uses kEnv{"env", "env.simple_spread", Access::kRead, "for E and N"};

  static OperatorContract contract() {
    return ContractBuilder(
               "policy.random",
               "Uniform random discrete actions: action(e, i) = StreamKey(seed + seed_offset, "
               "\"policy.random\", episode, step).below(5, e, i, 0); independent of threads and "
               "row blocks. Reads the env only for E and N. Shardable.")
        .inputs({kObs})
        .outputs({kActions})
        .params(kSeedOffset)
        .uses(kEnv)
        .shardable()
        .bind(env_shapes());
  }

  Status open(OpenContext& ctx) override {
    SimpleSpreadResource* env_res = nullptr;
    MF_RETURN_IF_ERROR(ctx.require_resource(kEnv, env_res));
    policy_ = std::make_unique<policy::RandomPolicy>(
        ctx.tick().seed + static_cast<uint64_t>(ctx.param(kSeedOffset)), env_res->env().agents());
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    policy_->act_rows(static_cast<uint64_t>(ctx.tick().episode),
                      static_cast<uint64_t>(ctx.tick().step), static_cast<int>(ctx.rows().begin),
                      static_cast<int>(ctx.rows().end), ctx.out(kActions).i32());
    return Status();
  }

 private:
  std::unique_ptr<policy::RandomPolicy> policy_;
};

class OracleOp : public Operator {
 public:
  static constexpr Param<int64_t> kHorizon = int_param("horizon", 3, "lookahead depth in steps")
                                                 .range(1, policy::AssignmentOracle::kMaxHorizon);
  static constexpr Param<double> kRestWeight =
      float_param("rest_weight", 1.0, "weight of the final rest-point distance").range(0.0, 1e6);
  static constexpr Param<double> kCollisionWeight =
      float_param("collision_weight", 1.0, "cost per predicted overlapping pair per lookahead step")
          .range(0.0, 1e6);
  static constexpr Param<double> kCollisionRadius =
      float_param("collision_radius", 0.3, "overlap distance between centres").range(0.0, 10.0);
  static constexpr Param<bool> kContactForces = bool_param(
      "contact_forces", true, "simulate contact forces against the others' predicted paths");
  static constexpr Uses kEnv{"env", "env.simple_spread", Access::kRead, "state to act on"};

  static OperatorContract contract() {
    return ContractBuilder(
               "policy.oracle",
               "Assignment oracle: agents are assigned to landmarks (Hungarian, min total "
               "distance) on the first step of each episode (rows whose step counter is 0), then "
               "each picks the action with the best short lookahead. Reads the env state. The "
               "assignment is not saved in state dicts (checkpoint at episode boundaries). "
               "Shardable.")
        .inputs({kObs})
        .outputs({kActions})
        .params(kHorizon, kRestWeight, kCollisionWeight, kCollisionRadius, kContactForces)
        .uses(kEnv)
        .shardable()
        .bind(env_shapes());
  }

  Status open(OpenContext& ctx) override {
    SimpleSpreadResource* env_res = nullptr;
    MF_RETURN_IF_ERROR(ctx.require_resource(kEnv, env_res));
    env_ = &env_res->env();
    if (env_->continuous()) return Status::error("policy.oracle needs a discrete env");
    policy::OracleOptions o;
    o.horizon = static_cast<int>(ctx.param(kHorizon));
    o.rest_weight = ctx.param(kRestWeight);
    o.collision_weight = ctx.param(kCollisionWeight);
    o.collision_radius = ctx.param(kCollisionRadius);
    o.contact_forces = ctx.param(kContactForces);
    oracle_ = std::make_unique<policy::AssignmentOracle>(env_->envs(), env_->agents(), o);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const int b = static_cast<int>(ctx.rows().begin), e = static_cast<int>(ctx.rows().end);
    // Assign every run of rows that were just reset (step counter 0): at step 0 of each episode.
    const int32_t* steps = env_->step_count();
    for (int r = b; r < e;) {
      if (steps[r] != 0) {
        ++r;
        continue;
      }
      int end = r;
      while (end < e && steps[end] == 0) ++end;
      oracle_->assign_rows(*env_, r, end);
      r = end;
    }
    oracle_->act_rows(*env_, b, e, ctx.out(kActions).i32());
    return Status();
  }

 private:
  const env::SimpleSpread* env_ = nullptr;
  std::unique_ptr<policy::AssignmentOracle> oracle_;
};

}  // namespace

Status register_policy_operators(Registry& reg) {
  MF_RETURN_IF_ERROR(reg.add_operator<RandomOp>());
  return reg.add_operator<OracleOp>();
}

}  // namespace mf
