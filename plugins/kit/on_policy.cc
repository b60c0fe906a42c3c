#include "plugins/kit/on_policy.h"

#include <algorithm>
#include <cstring>
#include <utility>

#include "graph/contract_builder.h"
#include "graph/operator.h"
#include "plugins/kit/kit.h"

namespace mf::kit {

const rl::RunningNorm* value_norm_of(const Resource* r) {
  const ValueNormSource* s = interface_cast<ValueNormSource>(r);
  return s == nullptr ? nullptr : s->value_norm();
}

ResourceContract RolloutResource::contract(std::string type_key) {
  ResourceContract rc;
  rc.type_key = std::move(type_key);
  rc.doc =
      "On-policy rollout of one episode (steps = the env's max_cycles, its envs and agents), "
      "GAE settings. Sized for the actor / critic inputs when the store node opens.";
  rc.params =
      params_of(env_param(), float_param("gamma", 0.99, "discount").range(0.0, 1.0),
                float_param("gae_lambda", 0.95, "GAE lambda").range(0.0, 1.0),
                bool_param("normalize_advantages", true, "normalise advantages over the rollout"));
  rc.dependencies = {env_dependency()};
  rc.memory = [](const ResourceSizing& sizing) -> std::vector<MemoryPart> {
    if (sizing.env == nullptr) return {};
    // configure() sizes it for the actor's and the critic's inputs once the store node opens;
    // estimated here for the widest inputs the kit's networks take: an observation row, or the
    // global state, each with a one-hot agent id.
    const EnvShape& s = *sizing.env;
    rl::RolloutConfig c;
    c.steps = s.episode_length;
    c.envs = s.envs;
    c.agents = s.agents;
    c.obs_dim = s.obs_width + s.agents;
    c.critic_dim = s.state_width + s.agents;
    std::vector<MemoryPart> parts = {
        {rl::RolloutBuffer::bytes_for(c), "rollout (T = " + std::to_string(c.steps) +
                                              ", E = " + std::to_string(c.envs) +
                                              ", N = " + std::to_string(c.agents) + ")"}};
    if (s.job_envs > s.envs) {  // a rank of a data-parallel job: the job's rollout too
      c.envs = s.job_envs;
      parts.push_back({rl::RolloutBuffer::bytes_for(c),
                       "the job's rollout (E = " + std::to_string(c.envs) + ")"});
    }
    return parts;
  };
  return rc;
}

Status RolloutResource::open(const ResourceContext& ctx) {
  name_ = ctx.name;
  auto shape = env_shape(ctx);
  if (!shape.ok()) return shape.status();
  envs_ = shape.value().envs;
  agents_ = shape.value().agents;
  steps_ = shape.value().episode_length;
  gamma_ = static_cast<float>(ctx.param_double("gamma"));
  lambda_ = static_cast<float>(ctx.param_double("gae_lambda"));
  normalize_ = ctx.param_bool("normalize_advantages");
  job_envs_ = shape.value().job_envs;
  if (ctx.collective == nullptr || ctx.collective->size() == 1) return Status();
  // Rank r holds envs [r E, (r+1) E) of the job's R E.
  ranks_ = ctx.collective->size();
  if (job_envs_ != envs_ * ranks_ || shape.value().first_env != ctx.collective->rank() * envs_)
    return Status::error(
        name_ + ": rank " + std::to_string(ctx.collective->rank()) + " of " +
        std::to_string(ranks_) + " holds envs [" + std::to_string(shape.value().first_env) + ", " +
        std::to_string(shape.value().first_env + envs_) + ") of " + std::to_string(job_envs_) +
        "; data-parallel training needs every rank's envs, in rank order, "
        "in blocks of one size");
  first_env_ = shape.value().first_env;
  channel_ = ctx.collective->open_channel();
  return Status();
}

void RolloutResource::gather_job() {
  if (!job_) return;
  const int T = buffer_->steps_stored();
  rows_.resize(buffer_->packed_bytes(T, envs_));
  buffer_->pack(rows_.data());
  job_->unpack_block(rows_.data(), first_env_, envs_, T);
  const size_t bytes = buffer_->packed_result_bytes();
  results_.resize(bytes);
  received_.resize(bytes * static_cast<size_t>(ranks_));
  buffer_->pack_results(results_.data());
  channel_->allgather(results_.data(), bytes, received_.data());
  for (int r = 0; r < ranks_; ++r)
    job_->unpack_results_block(received_.data() + static_cast<size_t>(r) * bytes, r * envs_, envs_,
                               T);
}

Status RolloutResource::configure(int actor_dim, int critic_dim) {
  if (buffer_ && buffer_->config().obs_dim == actor_dim &&
      buffer_->config().critic_dim == critic_dim)
    return Status();
  rl::RolloutConfig c;
  c.steps = steps_;
  c.envs = envs_;
  c.agents = agents_;
  c.obs_dim = actor_dim;
  c.critic_dim = critic_dim;
  if (std::string e = c.check(); !e.empty()) return Status::error(name_ + ": " + e);
  buffer_ = std::make_unique<rl::RolloutBuffer>(c);
  if (ranks_ > 1) {
    c.envs = job_envs_;
    if (std::string e = c.check(); !e.empty()) return Status::error(name_ + ": " + e);
    job_ = std::make_unique<rl::RolloutBuffer>(c);
  }
  return Status();
}

void RolloutStorePorts::store_step(ProcessContext& ctx, RolloutResource& rollout, int t) {
  rollout.store_step(t, ctx.in(kActionsTaken).i32(), ctx.in(kLogProbsTaken).f32(),
                     ctx.in(kValuesTaken).f32(), ctx.in(kReward).f32(), ctx.in(kTruncated).i32());
  ctx.out(kStored).i32()[0] = rollout.buffer().steps_stored();
}

Status RolloutResource::check_dims(const std::string& who, int E, int N) const {
  if (envs_ == E && agents_ == N) return Status();
  return Status::error(who + ": inputs are [E=" + std::to_string(E) + ", N=" + std::to_string(N) +
                       "], rollout '" + name_ + "' was sized for E=" + std::to_string(envs_) +
                       ", N=" + std::to_string(agents_));
}

Status RolloutResource::check_filled(const std::string& who) const {
  if (configured() && buffer_->steps_stored() > 0) return Status();
  return Status::error(who + ": rollout '" + name_ + "' is empty");
}

Result<int> RolloutResource::begin_step(const std::string& who, int64_t tick_step) {
  if (!configured()) return Status::error(who + ": rollout '" + name_ + "' was never configured");
  if (tick_step == 0) buffer_->clear();
  if (buffer_->full())
    return Status::error(who + ": rollout '" + name_ + "' is full (" + std::to_string(steps_) +
                         " steps = the env's max_cycles); the step graph ran more often");
  return buffer_->steps_stored();
}

void RolloutResource::store_step(int t, const int32_t* actions, const float* log_probs,
                                 const float* values, const float* rewards,
                                 const int32_t* truncated) {
  rl::RolloutBuffer& b = *buffer_;
  const size_t rows = static_cast<size_t>(envs_) * agents_;
  std::memcpy(b.actions(t), actions, rows * sizeof(int32_t));
  std::memcpy(b.log_probs(t), log_probs, rows * sizeof(float));
  std::memcpy(b.values(t), values, rows * sizeof(float));
  std::memcpy(b.rewards(t), rewards, rows * sizeof(float));
  for (int e = 0; e < envs_; ++e) {
    b.terminated(t)[e] = 0;
    b.truncated(t)[e] = static_cast<uint8_t>(truncated[e] != 0);
  }
  std::fill(b.truncation_values(t), b.truncation_values(t) + rows, 0.0f);
  b.commit_step();
}

Status compute_advantages(const std::string& who, RolloutResource& rollout,
                          const float* next_values, const Resource* critic) {
  MF_RETURN_IF_ERROR(rollout.check_filled(who));
  rl::RolloutBuffer& b = rollout.buffer();
  const int T = b.steps_stored(), E = rollout.envs(), N = rollout.agents();
  for (int t = 0; t + 1 < T; ++t)
    for (int e = 0; e < E; ++e)
      if (b.truncated(t)[e] != 0)
        return Status::error(who + ": env " + std::to_string(e) + " was truncated at step " +
                             std::to_string(t) +
                             ", before the last stored step; one rollout = one episode");
  const uint8_t* tr = b.truncated(T - 1);
  float* tv = b.truncation_values(T - 1);
  float* last = b.last_values();
  for (int e = 0; e < E; ++e) {
    const size_t r0 = static_cast<size_t>(e) * N;
    for (int i = 0; i < N; ++i) {
      // Truncated: bootstrap V(s_T) at the truncation; otherwise it is the rollout's tail.
      tv[r0 + i] = tr[e] ? next_values[r0 + i] : 0.0f;
      last[r0 + i] = tr[e] ? 0.0f : next_values[r0 + i];
    }
  }
  // GAE is per env row: this rank's envs here give the bits of the job's.
  b.compute_advantages(rollout.gamma(), rollout.lambda(), value_norm_of(critic));
  rollout.gather_job();
  if (rollout.normalize()) rollout.job_buffer().normalize_advantages();
  return Status();
}

namespace {

class AdvantagesOp : public Operator {
 public:
  static constexpr In kNextValues = In::f32(
      0, "next_values", "E, N", "critic values of the observation after the last stored step");
  static constexpr Out kReady =
      Out::i32(0, "ready", "1", "steps in the rollout (an ordering edge)");

  Status open(OpenContext& ctx) override {
    critic_ = ctx.resource_base("critic");
    if (critic_ == nullptr)
      return Status::error(ctx.node_id() + ": resource slot 'critic' is unbound");
    E_ = static_cast<int>(ctx.symbol("E"));
    N_ = static_cast<int>(ctx.symbol("N"));
    MF_RETURN_IF_ERROR(require_resource(ctx, "rollout", ro_));
    return ro_->check_dims(ctx.node_id(), E_, N_);
  }
  Status process(ProcessContext& ctx) override {
    MF_RETURN_IF_ERROR(compute_advantages(ctx.node_id(), *ro_, ctx.in(kNextValues).f32(), critic_));
    ctx.out(kReady).i32()[0] = ro_->job_buffer().steps_stored();
    return Status();
  }

 private:
  const Resource* critic_ = nullptr;
  RolloutResource* ro_ = nullptr;
  int E_ = 0, N_ = 0;
};

}  // namespace

Status register_advantages(Registry& registry, const PluginOwner* owner, const std::string& name,
                           const std::string& rollout_type, const std::string& critic_type) {
  const Uses rollout{"rollout", rollout_type, Access::kWrite, "the rollout"};
  const Uses critic{"critic", critic_type, Access::kRead, "value normaliser"};
  const OperatorContract c =
      ContractBuilder(name,
                      "Bootstrap V(s_T) at the truncation of the last stored step (or as the tail "
                      "value), GAE(lambda) with ValueNorm denormalisation, advantage "
                      "normalisation.")
          .inputs({AdvantagesOp::kNextValues})
          .outputs({AdvantagesOp::kReady})
          .uses(rollout, critic);
  return registry.add_operator(c, operator_factory_of<AdvantagesOp>(), owner);
}

}  // namespace mf::kit
