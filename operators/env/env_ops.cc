#include "operators/env/env_ops.h"

#include <cstring>
#include <string>
#include <utility>
#include <vector>

namespace mf {

namespace {

using nlohmann::json;

// The slot every env operator binds to an env.simple_spread resource.
constexpr Uses env_slot(Access access, std::string_view doc) {
  return {"env", "env.simple_spread", access, doc};
}

ShapeBinder env_shapes() {
  return bind_from_resource("env", {{"E", "envs"}, {"N", "agents"}});
}

std::string shape_text(const Shape& s) {
  return s.to_string();
}

// Doubles <-> i32 word pairs (exact round trip through a StateDict, which has f32/i32 tensors).
Tensor pack_doubles(const std::vector<double>& v, const Shape& shape) {
  Tensor t(DType::kI32, shape);
  std::memcpy(t.i32(), v.data(), v.size() * sizeof(double));
  return t;
}

bool unpack_doubles(const StateDict& in, const std::string& key, size_t n, std::vector<double>* out,
                    std::string* error) {
  auto it = in.tensors.find(key);
  if (it == in.tensors.end()) {
    *error = "missing tensor '" + key + "'";
    return false;
  }
  if (it->second.dtype() != DType::kI32 || static_cast<size_t>(it->second.numel()) != 2 * n) {
    *error = "tensor '" + key + "' has " + std::to_string(it->second.numel()) +
             " elements, expected " + std::to_string(2 * n) + " i32 words";
    return false;
  }
  out->resize(n);
  std::memcpy(out->data(), it->second.i32(), n * sizeof(double));
  return true;
}

// The env resource of the slot, which must be open.
Status require_env(OpenContext& ctx, const Uses& use, SimpleSpreadResource*& out) {
  MF_RETURN_IF_ERROR(ctx.require_resource(use, out));
  if (!out->is_open()) return Status::error("resource 'env' is not open");
  return Status();
}

// ---------------------------------------------------------------------------------------------

class ResetOp : public Operator {
 public:
  static constexpr Out kReady =
      Out::i32(0, "ready", "E", "1 for every reset row (an ordering edge)");
  static constexpr Param<int64_t> kSeedOffset =
      int_param("seed_offset", 0, "added to the pipeline seed (disjoint evaluation streams)")
          .range(0, 1e15);
  static constexpr Uses kEnv = env_slot(Access::kWrite, "the environment to reset");

  static OperatorContract contract() {
    return ContractBuilder("env.reset",
                           "Counter-based reset of every env row: positions from StreamKey(seed + "
                           "seed_offset, \"env.reset\", episode, 0); velocities and step counters "
                           "become 0. Shardable.")
        .outputs({kReady})
        .params(kSeedOffset)
        .uses(kEnv)
        .shardable()
        .bind(env_shapes());
  }

  Status open(OpenContext& ctx) override {
    SimpleSpreadResource* env_res = nullptr;
    MF_RETURN_IF_ERROR(require_env(ctx, kEnv, env_res));
    env_ = &env_res->env();
    seed_offset_ = static_cast<uint64_t>(ctx.param(kSeedOffset));
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const int b = static_cast<int>(ctx.rows().begin), e = static_cast<int>(ctx.rows().end);
    env_->reset_rows(b, e, ctx.tick().seed + seed_offset_,
                     static_cast<uint64_t>(ctx.tick().episode));
    int32_t* ready = ctx.out(kReady).i32();
    for (int r = b; r < e; ++r) ready[r] = 1;
    return Status();
  }

 private:
  env::SimpleSpread* env_ = nullptr;
  uint64_t seed_offset_ = 0;
};

class ObserveOp : public Operator {
 public:
  static constexpr Out kObs =
      Out::f32(0, "obs", "E, N, 6*N", "per-agent observations (PettingZoo order)");
  static constexpr Out kState =
      Out::f32(1, "state", "E, 6*N*N", "all observations concatenated (state())");
  static constexpr Out kPositions = Out::f32(2, "positions", "E, N, 2", "agent positions");
  static constexpr Out kLandmarks = Out::f32(3, "landmarks", "E, N, 2", "landmark positions");
  static constexpr Uses kEnv = env_slot(Access::kRead, "the environment");

  static OperatorContract contract() {
    return ContractBuilder("env.observe",
                           "Observations and state of the current (post-step) world. Shardable.")
        .outputs({kObs, kState, kPositions, kLandmarks})
        .uses(kEnv)
        .shardable()
        .bind(env_shapes());
  }

  Status open(OpenContext& ctx) override {
    SimpleSpreadResource* env_res = nullptr;
    MF_RETURN_IF_ERROR(require_env(ctx, kEnv, env_res));
    env_ = &env_res->env();
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const int b = static_cast<int>(ctx.rows().begin), e = static_cast<int>(ctx.rows().end);
    env_->observe_rows(b, e, ctx.out(kObs).f32());
    env_->state_rows(b, e, ctx.out(kState).f32());
    env_->positions_rows(b, e, ctx.out(kPositions).f32());
    env_->landmarks_rows(b, e, ctx.out(kLandmarks).f32());
    return Status();
  }

 private:
  const env::SimpleSpread* env_ = nullptr;
};

class StepOp : public Operator {
 public:
  static constexpr In kActions = In::i32(0, "actions", "E, N", "discrete actions 0..4").optional();
  static constexpr In kActionsContinuous =
      In::f32(1, "actions_continuous", "E, N, 5", "continuous actions in [0, 1]").optional();
  static constexpr Out kReward =
      Out::f32(0, "reward", "E, N", "r_i at the env's current local_ratio");
  static constexpr Out kDone =
      Out::i32(1, "done", "E",
               "1 where the episode ended (simple_spread never terminates, so == truncated)");
  static constexpr Out kTruncated =
      Out::i32(2, "truncated", "E", "1 where step_count reached max_cycles");
  static constexpr Out kGlobal = Out::f32(3, "global_reward", "E", "G = -sum_l D_l");
  static constexpr Out kLocal =
      Out::f32(4, "local_reward", "E, N", "C_i, the collision penalty of agent i");
  static constexpr Out kColliding =
      Out::i32(5, "colliding_pairs", "E", "agent pairs closer than 0.3");
  static constexpr Out kNearest =
      Out::f32(6, "nearest", "E, N", "D_l: distance of landmark l to its nearest agent");
  static constexpr Uses kEnv = env_slot(Access::kWrite, "the environment to step");

  static OperatorContract contract() {
    return ContractBuilder(
               "env.step",
               "One step of every env row. Connect exactly one action input (matching the env's "
               "`continuous`). Actions out of range / NaN, stepping an env that was never reset or "
               "whose episode is truncated are errors naming the env (and agent). Rewards use the "
               "env's current local_ratio (set by curriculum.decay). Shardable.")
        .inputs({kActions, kActionsContinuous})
        .outputs({kReward, kDone, kTruncated, kGlobal, kLocal, kColliding, kNearest})
        .uses(kEnv)
        .shardable()
        .bind(env_shapes());
  }

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(require_env(ctx, kEnv, res_));
    env_ = &res_->env();
    const bool discrete_in = ctx.has_input(kActions),
               continuous_in = ctx.has_input(kActionsContinuous);
    if (discrete_in == continuous_in)
      return Status::error(
          "connect exactly one of 'actions' (discrete) and "
          "'actions_continuous'");
    if (continuous_in != env_->continuous())
      return Status::error(std::string("env is ") +
                           (env_->continuous() ? "continuous: connect 'actions_continuous'"
                                               : "discrete: connect 'actions'"));
    port_ = continuous_in ? &kActionsContinuous : &kActions;
    expected_ = continuous_in ? Shape{env_->envs(), env_->agents(), env::kActions}
                              : Shape{env_->envs(), env_->agents()};
    return check_shape(ctx);
  }

  Status process(ProcessContext& ctx) override {
    MF_RETURN_IF_ERROR(check_shape(ctx));
    const int b = static_cast<int>(ctx.rows().begin), e = static_cast<int>(ctx.rows().end);
    if (std::string m = env_->check_can_step(b, e); !m.empty()) return Status::error(m);
    const Tensor& a = ctx.in(*port_);
    if (port_ == &kActions) {
      if (std::string m = env_->check_actions(a.i32(), b, e); !m.empty()) return Status::error(m);
      env_->step_rows(b, e, a.i32());
    } else {
      if (std::string m = env_->check_continuous_actions(a.f32(), b, e); !m.empty())
        return Status::error(m);
      env_->step_continuous_rows(b, e, a.f32());
    }
    res_->count_steps(b, e);
    const int n = env_->agents();
    const int64_t q0 = static_cast<int64_t>(b) * n, q1 = static_cast<int64_t>(e) * n;
    float* reward = ctx.out(kReward).f32();
    float* local = ctx.out(kLocal).f32();
    float* nearest = ctx.out(kNearest).f32();
    const double* rw = env_->rewards();
    const double* lc = env_->local_reward();
    const double* nr = env_->landmark_nearest_distance();
    for (int64_t q = q0; q < q1; ++q) {
      reward[q] = static_cast<float>(rw[q]);
      local[q] = static_cast<float>(lc[q]);
      nearest[q] = static_cast<float>(nr[q]);
    }
    int32_t* done = ctx.out(kDone).i32();
    int32_t* trunc = ctx.out(kTruncated).i32();
    float* global = ctx.out(kGlobal).f32();
    int32_t* coll = ctx.out(kColliding).i32();
    const uint8_t* tr = env_->truncated();
    const double* gl = env_->global_reward();
    const int32_t* cp = env_->colliding_pairs();
    for (int r = b; r < e; ++r) {
      trunc[r] = tr[r];
      done[r] = tr[r];  // simple_spread never terminates: done == truncated
      global[r] = static_cast<float>(gl[r]);
      coll[r] = cp[r];
    }
    return Status();
  }

 private:
  Status check_shape(NodeContext& ctx) const {
    const Tensor& a = ctx.in(*port_);
    if (a.shape() != expected_)
      return Status::error("input '" + std::string(port_->name) + "' has shape " +
                           shape_text(a.shape()) + ", expected " + shape_text(expected_) + " [" +
                           std::string(port_->shape) + "]");
    return Status();
  }

  SimpleSpreadResource* res_ = nullptr;
  env::SimpleSpread* env_ = nullptr;
  const In* port_ = &kActions;  // the connected action input
  Shape expected_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------

namespace {

// The env's configuration from its resolved parameters (validated by the contract's ranges):
// for open() and, before anything opens, for the memory estimate and the static EnvShape.
Result<env::SpreadConfig> spread_config(const nlohmann::json& params) {
  env::SpreadConfig c;
  try {
    c.agents = params.at("agents").get<int>();
    c.envs = params.at("envs").get<int>();
    c.max_cycles = params.at("max_cycles").get<int>();
    c.local_ratio = params.at("local_ratio").get<double>();
    c.continuous = params.at("continuous").get<bool>();
    // Absent in hand-written parameter objects of older callers: one process.
    c.first_env = params.value("first_env", 0);
    c.job_envs = params.value("job_envs", 0);
  } catch (const nlohmann::json::exception& e) {
    return Status::error(std::string("env.simple_spread parameters: ") + e.what());
  }
  if (std::string m = env::SimpleSpread::validate(c); !m.empty()) return Status::error(m);
  return c;
}

}  // namespace

Status SimpleSpreadResource::open(const ResourceContext& ctx) {
  auto config = spread_config(*ctx.params);
  if (!config.ok()) return config.status();
  const env::SpreadConfig& c = config.value();
  env_ = std::make_unique<env::SimpleSpread>(c);
  shape_ = simple_spread_shape(c);
  row_steps_.assign(static_cast<size_t>(c.envs), 0);
  return Status();
}

const void* SimpleSpreadResource::find_interface(std::string_view id) const {
  if (id == EnvShape::kInterfaceId) return env_ ? &shape_ : nullptr;
  if (id == CounterSource::kInterfaceId) return static_cast<const CounterSource*>(this);
  if (id == EnvRowsState::kInterfaceId)
    return env_ ? static_cast<const EnvRowsState*>(this) : nullptr;
  return nullptr;
}

Result<StateDict> SimpleSpreadResource::merge_ranks(const std::vector<StateDict>& ranks) const {
  if (ranks.empty()) return Status::error("no rank states to merge");
  StateDict job = ranks.front();
  for (size_t r = 1; r < ranks.size(); ++r) {
    const StateDict& d = ranks[r];
    if (d.scalars != job.scalars || d.strings != job.strings)
      return Status::error("rank " + std::to_string(r) + "'s env state differs from rank 0's " +
                           "beyond its env rows");
    for (const auto& [k, v] : d.ints) {
      auto it = job.ints.find(k);
      if (it == job.ints.end()) return Status::error("rank 0's env state has no '" + k + "'");
      if (k == "envs" || k == "env_steps")
        it->second += v;
      else if (it->second != v)
        return Status::error("rank " + std::to_string(r) + "'s env '" + k +
                             "' differs from rank 0's");
    }
  }
  for (auto& [name, t] : job.tensors) {
    Shape shape = t.shape();
    std::vector<const Tensor*> parts;
    for (const StateDict& d : ranks) {
      auto it = d.tensors.find(name);
      if (it == d.tensors.end() || it->second.dtype() != t.dtype() || it->second.rank() < 1)
        return Status::error("env tensor '" + name + "' is missing or differs between ranks");
      parts.push_back(&it->second);
    }
    shape[0] = 0;
    for (const Tensor* p : parts) shape[0] += p->dim(0);
    Tensor joined(t.dtype(), shape);
    size_t at = 0;
    for (const Tensor* p : parts) {
      std::memcpy(joined.data<std::byte>() + at, p->data<std::byte>(), p->bytes());
      at += p->bytes();
    }
    t = std::move(joined);
  }
  return job;
}

Result<StateDict> SimpleSpreadResource::rank_part(const StateDict& job) const {
  const int64_t first = shape_.first_env, envs = shape_.envs;
  StateDict part = job;
  for (auto& [name, t] : part.tensors) {
    if (t.rank() < 1 || t.dim(0) != shape_.job_envs)
      return Status::error("env tensor '" + name + "' has " +
                           std::to_string(t.rank() ? t.dim(0) : 0) + " rows, not the job's " +
                           std::to_string(shape_.job_envs) + " envs");
    Shape shape = t.shape();
    shape[0] = envs;
    Tensor rows(t.dtype(), shape);
    const size_t row_bytes = t.bytes() / static_cast<size_t>(t.dim(0));
    std::memcpy(rows.data<std::byte>(),
                t.data<std::byte>() + static_cast<size_t>(first) * row_bytes, rows.bytes());
    t = std::move(rows);
  }
  part.ints["envs"] = envs;
  if (auto it = part.ints.find("env_steps"); it != part.ints.end() && first != 0) it->second = 0;
  return part;
}

EnvShape simple_spread_shape(const env::SpreadConfig& config) {
  const int n = config.agents;
  EnvShape s;
  s.agents = n;
  s.envs = config.envs;
  s.first_env = config.first_env;
  s.job_envs = config.job_envs == 0 ? config.envs : config.job_envs;
  s.episode_length = config.max_cycles;
  // Offsets as observe_kernel in simple_spread.cc writes them.
  s.obs_layout = {
      {ObsSegmentKind::kOwnVelocity, 0, 1, 2},
      {ObsSegmentKind::kOwnPosition, 2, 1, 2},
      {ObsSegmentKind::kLandmarkOffset, 4, n, 2},
      {ObsSegmentKind::kOtherAgentOffset, 4 + 2 * n, n - 1, 2},
      {ObsSegmentKind::kCommunication, 4 * n + 2, n - 1, 2},
  };
  s.obs_width = 6 * n;
  s.state_width = 6 * n * n;  // state_rows: every agent's observation row, agent-major
  if (config.continuous) {
    s.action.kind = ActionKind::kContinuous;
    s.action.dim = env::kActions;
    s.action.low = 0.0f;
    s.action.high = 1.0f;
  } else {
    s.action.kind = ActionKind::kDiscrete;
    s.action.actions = env::kActions;
  }
  return s;
}

int64_t SimpleSpreadResource::env_steps() const {
  int64_t n = 0;
  for (int64_t s : row_steps_) n += s;
  return n;
}

void SimpleSpreadResource::add_counters(std::map<std::string, int64_t>& out) const {
  if (!env_) return;
  const int64_t n = env_steps();
  out["env_steps"] += n;
  out["agent_steps"] += n * env_->agents();
  out["episodes"] += n / env_->max_cycles();  // finished single-env episodes (no termination)
}

int64_t SimpleSpreadResource::saved_bytes(const env::SpreadConfig& c) {
  // As save_state: three [E, N, 2] double tensors (positions, velocities, landmarks: as many
  // as agents), two int32 per env.
  const int64_t e = c.envs, n = c.agents;
  return 3 * e * n * 2 * static_cast<int64_t>(sizeof(double)) +
         2 * e * static_cast<int64_t>(sizeof(int32_t));
}

Status SimpleSpreadResource::save_state(StateDict& out) const {
  if (!env_) return Status::error("env is not open");
  const env::SpreadState s = env_->save_state();
  const int64_t e = s.envs, n = s.agents;
  out.tensors["agent_pos"] = pack_doubles(s.agent_pos, Shape{e, n, 2, 2});
  out.tensors["agent_vel"] = pack_doubles(s.agent_vel, Shape{e, n, 2, 2});
  out.tensors["landmark_pos"] = pack_doubles(s.landmark_pos, Shape{e, n, 2, 2});
  Tensor steps(DType::kI32, Shape{e});
  Tensor ready(DType::kI32, Shape{e});
  for (int64_t i = 0; i < e; ++i) {
    steps.i32()[i] = s.step_count[static_cast<size_t>(i)];
    ready.i32()[i] = s.ready[static_cast<size_t>(i)];
  }
  out.tensors["step_count"] = std::move(steps);
  out.tensors["ready"] = std::move(ready);
  out.scalars["local_ratio"] = s.local_ratio;
  out.ints["agents"] = n;
  out.ints["envs"] = e;
  out.ints["max_cycles"] = s.max_cycles;
  out.ints["env_steps"] = env_steps();
  return Status();
}

Status SimpleSpreadResource::load_state(const StateDict& in) {
  if (!env_) return Status::error("env is not open");
  env::SpreadState s = env_->save_state();
  const size_t en2 = static_cast<size_t>(s.envs) * static_cast<size_t>(s.agents) * 2;
  std::string err;
  if (!unpack_doubles(in, "agent_pos", en2, &s.agent_pos, &err) ||
      !unpack_doubles(in, "agent_vel", en2, &s.agent_vel, &err) ||
      !unpack_doubles(in, "landmark_pos", en2, &s.landmark_pos, &err))
    return Status::error(err);
  for (const char* key : {"step_count", "ready"}) {
    auto it = in.tensors.find(key);
    if (it == in.tensors.end() || it->second.dtype() != DType::kI32 || it->second.numel() != s.envs)
      return Status::error(std::string("missing or mis-sized i32 tensor '") + key + "'");
  }
  const Tensor& steps = in.tensors.at("step_count");
  const Tensor& ready = in.tensors.at("ready");
  for (int i = 0; i < s.envs; ++i) {
    s.step_count[static_cast<size_t>(i)] = steps.i32()[i];
    s.ready[static_cast<size_t>(i)] = static_cast<uint8_t>(ready.i32()[i] != 0);
  }
  if (auto it = in.scalars.find("local_ratio"); it != in.scalars.end()) s.local_ratio = it->second;
  if (auto it = in.ints.find("max_cycles"); it != in.ints.end())
    s.max_cycles = static_cast<int>(it->second);
  if (std::string m = env_->load_state(s); !m.empty()) return Status::error(m);
  // The loaded total goes on row 0 (only the sum is observable).
  row_steps_.assign(row_steps_.size(), 0);
  if (auto it = in.ints.find("env_steps"); it != in.ints.end() && !row_steps_.empty())
    row_steps_[0] = it->second;
  return Status();
}

Status register_env_operators(Registry& reg) {
  {
    ResourceContract rc;
    rc.type_key = "env.simple_spread";
    rc.doc =
        "PettingZoo simple_spread_v3, vectorised over `envs` x `agents` (N agents, N "
        "landmarks). Bound as slot 'env'; its operators bind E = envs and N = agents.";
    ParamSpec lr;
    lr.name = "local_ratio";
    lr.kind = ParamKind::kFloat;
    lr.default_value = 0.5;
    lr.min = 0.0;
    lr.max = 1.0;
    lr.doc =
        "lambda of r_i = (1 - lambda) global + lambda local_i at the start; "
        "curriculum.decay overwrites it per episode";
    ParamSpec cont;
    cont.name = "continuous";
    cont.kind = ParamKind::kBool;
    cont.default_value = false;
    cont.doc = "continuous actions [E, N, 5] in [0, 1] instead of discrete 0..4";
    rc.params = params_of(
        int_param("agents", 3, "N: agents (and landmarks) per env").range(1, 64),
        int_param("envs", 1, "E: parallel environments").range(1, 1 << 20),
        int_param("max_cycles", 25, "steps per episode (truncation)").range(1, 1000000), lr, cont,
        int_param("first_env", 0,
                  "the job's index of env 0 (data-parallel training sets it per rank): the "
                  "random streams of env e are keyed by first_env + e")
            .range(0, 1 << 20),
        int_param("job_envs", 0,
                  "the envs of the whole data-parallel job (0: envs); first_env + envs <= "
                  "job_envs")
            .range(0, 1 << 20));
    rc.provides = {std::string(EnvShape::kInterfaceId), std::string(CounterSource::kInterfaceId),
                   std::string(EnvRowsState::kInterfaceId)};
    rc.static_env_shape = [](const nlohmann::json& params) -> Result<EnvShape> {
      auto c = spread_config(params);
      if (!c.ok()) return c.status();
      return simple_spread_shape(c.value());
    };
    rc.memory = [](const ResourceSizing& sizing) -> std::vector<MemoryPart> {
      auto c = spread_config(*sizing.params);
      if (!c.ok()) return {};  // reported by the parameter checks
      return {{env::SimpleSpread::state_bytes(c.value()) +
                   static_cast<int64_t>(sizeof(int64_t)) * c.value().envs,  // + row_steps_
               "env state (E = " + std::to_string(c.value().envs) +
                   ", N = " + std::to_string(c.value().agents) + ")",
               /*on_first_write=*/false, SimpleSpreadResource::saved_bytes(c.value())}};
    };
    MF_RETURN_IF_ERROR(reg.add_resource(rc, resource_factory_of<SimpleSpreadResource>()));
  }
  MF_RETURN_IF_ERROR(reg.add_operator<ResetOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<ObserveOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<StepOp>());
  return Status();
}

}  // namespace mf
