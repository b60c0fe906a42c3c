// On-policy pieces any actor-critic plugin reuses: a rollout resource of one episode sized by
// its env dependency, the ports of a store operator, and an advantages operator (bootstrap + GAE +
// normalisation). Neither knows the critic's type: the advantages node reaches the value normaliser
// through ValueNormSource, an interface any critic resource can provide (or not: raw values).
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "graph/contract_builder.h"
#include "graph/operator.h"
#include "graph/registry.h"
#include "graph/resource.h"
#include "operators/rl/rollout_buffer.h"

namespace mf::kit {

// A critic whose values are normalised (MAPPO's ValueNorm) provides this under kInterfaceId
// (find_interface, contract `provides`); a resource without it is read as raw values.
class ValueNormSource {
 public:
  static constexpr std::string_view kInterfaceId = "mf.value_norm";
  virtual ~ValueNormSource() = default;
  // The normaliser to denormalise values with, or nullptr when values are in return scale.
  virtual const rl::RunningNorm* value_norm() const = 0;
};
// The value normaliser of `r` (nullptr when r does not provide ValueNormSource or has none).
const rl::RunningNorm* value_norm_of(const Resource* r);

// rl::RolloutBuffer of one episode (steps = the env's episode length, its envs and agents).
// Params env, gamma, gae_lambda, normalize_advantages; no state between episodes.
class RolloutResource : public Resource {
 public:
  static ResourceContract contract(std::string type_key);
  Status open(const ResourceContext& ctx) override;
  // Allocates the buffer for these input widths (once; again only if they change).
  Status configure(int actor_dim, int critic_dim);
  bool configured() const { return buffer_ != nullptr; }
  // The rollout of this process's envs (what store operators write).
  rl::RolloutBuffer& buffer() { return *buffer_; }
  // The rollout the learners read: every env of the job. In one process that is buffer(). In a
  // data-parallel job (ResourceContext::collective) gather_job(), after the advantages of
  // buffer(), puts this rank's rows in their place and every rank's advantages and returns in
  // theirs: the normalisations see the job's, and the update blocks this rank computes read
  // only its own envs' rows.
  rl::RolloutBuffer& job_buffer() { return job_ ? *job_ : *buffer_; }
  void gather_job();
  int envs() const { return envs_; }
  int agents() const { return agents_; }
  const std::string& name() const { return name_; }
  float gamma() const { return gamma_; }
  float lambda() const { return lambda_; }
  bool normalize() const { return normalize_; }
  // Errors unless the rollout was sized for [E, N]; `who` names the asking node.
  Status check_dims(const std::string& who, int E, int N) const;
  // The step about to be stored: clears the rollout at tick step 0 (one rollout = one episode);
  // an error naming `who` when it is full.
  Result<int> begin_step(const std::string& who, int64_t tick_step);
  // Copies step t's E*N rows (truncated: one flag per env; never terminated), zeroes its
  // truncation values (advantages bootstraps them) and commits the step.
  void store_step(int t, const int32_t* actions, const float* log_probs, const float* values,
                  const float* rewards, const int32_t* truncated);
  // Errors unless at least one step is stored.
  Status check_filled(const std::string& who) const;

 private:
  std::string name_;
  int envs_ = 0, agents_ = 0, steps_ = 0;
  float gamma_ = 0.99f, lambda_ = 0.95f;
  bool normalize_ = true;
  std::unique_ptr<rl::RolloutBuffer> buffer_;
  // Data-parallel only: the job's rollout, the channel it is gathered over, its staging bytes.
  std::unique_ptr<rl::RolloutBuffer> job_;
  std::unique_ptr<Collective::Channel> channel_;
  int ranks_ = 1, first_env_ = 0, job_envs_ = 0;
  std::vector<std::byte> rows_, results_, received_;
};

// The ports of an on-policy store operator (PPO's, GACRL's): derive the operator from it and
// list these in its contract; store_step copies step t's actions, log-probs, values, rewards and
// truncation flags (the operator writes the network inputs itself).
struct RolloutStorePorts {
  static constexpr In kObsTaken =
      In::f32(0, "obs", "E, N, 6*N", "observations the actions were taken on");
  static constexpr In kActionsTaken = In::i32(1, "actions", "E, N", "actions taken");
  static constexpr In kLogProbsTaken = In::f32(2, "log_probs", "E, N", "their log-probabilities");
  static constexpr In kValuesTaken = In::f32(3, "values", "E, N", "V(s_t), critic scale");
  static constexpr In kReward = In::f32(4, "reward", "E, N", "reward to learn from");
  static constexpr In kTruncated =
      In::i32(5, "truncated", "E", "1 where the episode was truncated");
  static constexpr Out kStored = Out::i32(0, "stored", "1", "steps stored so far");
  // After the inputs of step t were written: commits it and writes `stored`.
  static void store_step(ProcessContext& ctx, RolloutResource& rollout, int t);
};

// The advantages step on a filled rollout: next_values [E*N] bootstraps V(s_T) at the
// truncation of the last stored step (or is the tail value), then GAE(lambda) with the
// normaliser of `critic` (value_norm_of: none = raw values) and, if set, advantage
// normalisation. Errors (naming `who`) on an empty rollout or a truncation before the last step.
Status compute_advantages(const std::string& who, RolloutResource& rollout,
                          const float* next_values, const Resource* critic);

// Registers operator `name`: next_values [E, N] -> ready i32 [1]; writes slot "rollout"
// (rollout_type), reads slot "critic" (critic_type) for its ValueNormSource.
Status register_advantages(Registry& registry, const PluginOwner* owner, const std::string& name,
                           const std::string& rollout_type, const std::string& critic_type);

}  // namespace mf::kit
