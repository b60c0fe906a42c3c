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

ParamSpec number(std::string name, ParamKind kind, nlohmann::json def, double lo, double hi,
                 std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.kind = kind;
  p.default_value = std::move(def);
  p.min = lo;
  p.max = hi;
  p.doc = std::move(doc);
  return p;
}

PortSpec obs_port() {
  return PortSpec{"obs",
                  std::string(kTypeTensorF32),
                  {"E", "N", "6*N"},
                  "observations (not used: lets the policy stand where a learned one reads them "
                  "and orders it after env.observe)",
                  true};
}

PortSpec actions_port() {
  return PortSpec{
      "actions", std::string(kTypeTensorI32), {"E", "N"}, "discrete actions 0..4", false};
}

class RandomOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto r = ctx.require_resource<SimpleSpreadResource>("env");
    if (!r.ok()) return r.status();
    policy_ = std::make_unique<policy::RandomPolicy>(
        ctx.tick().seed + static_cast<uint64_t>(ctx.param_int("seed_offset")),
        r.value()->env().agents());
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    policy_->act_rows(static_cast<uint64_t>(ctx.tick().episode),
                      static_cast<uint64_t>(ctx.tick().step), static_cast<int>(ctx.rows().begin),
                      static_cast<int>(ctx.rows().end), ctx.out(0).i32());
    return Status();
  }

 private:
  std::unique_ptr<policy::RandomPolicy> policy_;
};

class OracleOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto r = ctx.require_resource<SimpleSpreadResource>("env");
    if (!r.ok()) return r.status();
    env_ = &r.value()->env();
    if (env_->continuous()) return Status::error("policy.oracle needs a discrete env");
    policy::OracleOptions o;
    o.horizon = static_cast<int>(ctx.param_int("horizon"));
    o.rest_weight = ctx.param_double("rest_weight");
    o.collision_weight = ctx.param_double("collision_weight");
    o.collision_radius = ctx.param_double("collision_radius");
    o.contact_forces = ctx.param_bool("contact_forces");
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
    oracle_->act_rows(*env_, b, e, ctx.out(0).i32());
    return Status();
  }

 private:
  const env::SimpleSpread* env_ = nullptr;
  std::unique_ptr<policy::AssignmentOracle> oracle_;
};

}  // namespace

Status register_policy_operators(Registry& reg) {
  const ShapeBinder shapes = bind_from_resource("env", {{"E", "envs"}, {"N", "agents"}});
  {
    OperatorContract c;
    c.name = "policy.random";
    c.doc =
        "Uniform random discrete actions: action(e, i) = StreamKey(seed + seed_offset, "
        "\"policy.random\", episode, step).below(5, e, i, 0); independent of threads and "
        "row blocks. Reads the env only for E and N. Shardable.";
    c.inputs = {obs_port()};
    c.outputs = {actions_port()};
    c.params = {number("seed_offset", ParamKind::kInt, 0, 0, 1e15, "added to the pipeline seed")};
    c.resources = {ResourceUse{"env", "env.simple_spread", Access::kRead, "for E and N"}};
    c.shardable = true;
    c.bind = shapes;
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<RandomOp>()));
  }
  {
    OperatorContract c;
    c.name = "policy.oracle";
    c.doc =
        "Assignment oracle: agents are assigned to landmarks (Hungarian, min total "
        "distance) on the first step of each episode (rows whose step counter is 0), then "
        "each picks the action with the best short lookahead. Reads the env state. The "
        "assignment is not saved in state dicts (checkpoint at episode boundaries). "
        "Shardable.";
    c.inputs = {obs_port()};
    c.outputs = {actions_port()};
    ParamSpec contact;
    contact.name = "contact_forces";
    contact.kind = ParamKind::kBool;
    contact.default_value = true;
    contact.doc = "simulate contact forces against the others' predicted paths";
    c.params = {number("horizon", ParamKind::kInt, 3, 1, policy::AssignmentOracle::kMaxHorizon,
                       "lookahead depth in steps"),
                number("rest_weight", ParamKind::kFloat, 1.0, 0.0, 1e6,
                       "weight of the final rest-point distance"),
                number("collision_weight", ParamKind::kFloat, 1.0, 0.0, 1e6,
                       "cost per predicted overlapping pair per lookahead step"),
                number("collision_radius", ParamKind::kFloat, 0.3, 0.0, 10.0,
                       "overlap distance between centres"),
                contact};
    c.resources = {ResourceUse{"env", "env.simple_spread", Access::kRead, "state to act on"}};
    c.shardable = true;
    c.bind = shapes;
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<OracleOp>()));
  }
  return Status();
}

}  // namespace mf
