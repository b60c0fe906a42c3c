// QMIX (Rashid et al., 2018) on the nn library: a per-agent Q network with shared parameters
// (own observation + one-hot agent id), a monotonic mixing network whose weights come from
// hypernetworks on the global state, target copies of both, double-Q TD targets on the team
// reward, one optimiser over all parameters with gradient-norm clipping.
//
// Layout: agent rows r = b * N + i (b = transition, i = agent); the global state of transition b
// is its N observations side by side (simple_spread's state()), i.e. the same memory read as
// [B, N * obs_dim]. Everything lives in one ParamStore (agent then mixer) so the one loss has one
// gradient buffer per row block; the target networks are the same modules built in a second
// store of identical layout, so a hard update is one copy of the flat value buffer.
//
// Threads: train() is split by the caller into fixed blocks of `block_rows` transitions
// (compute_block, any thread, each block its own tape and gradient buffer), then apply() sums the
// block gradients in block order and steps: the same bits for any thread count.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/counter_rng.h"
#include "base/schedule.h"
#include "base/state_dict.h"
#include "base/status.h"
#include "operators/gacrl/entity_input.h"
#include "operators/nn/modules.h"
#include "operators/nn/optim.h"

namespace mf::qmix {

enum class TeamReward : uint8_t { kSum, kMean };  // over the agents' stepped rewards
enum class Optimiser : uint8_t { kAdam, kRmsprop };

struct QmixConfig {
  int agents = 0;   // N
  int obs_dim = 0;  // per agent
  int actions = 0;
  // Agent network over [obs, one-hot id]: an MLP with `layers` hidden layers of `hidden` (ReLU),
  // or (recurrent) PyMARL's RNN agent: Linear(hidden) + ReLU, a GRU cell of `hidden` units whose
  // state is carried from step to step and zeroed at episode start, Linear(actions).
  int hidden = 64;
  int layers = 2;
  bool recurrent = false;
  // Set (MLP agent only): the MLP reads the mean-pooled latent of an entity encoder over the
  // observation, then the one-hot id (gacrl::EntityInput), instead of [obs, id].
  std::optional<gacrl::EntityTrunk> entities;
  int block_episodes = 4;  // recurrent: episodes per gradient block (fixed: the summation order)
  // Mixer: hypernetworks on the state.
  int embed = 32;            // mixing hidden width
  int hypernet_hidden = 64;  // hidden width of the two-layer weight hypernetworks
  int hypernet_layers = 2;   // 1: linear hypernetworks, 2: one ReLU hidden layer
  double gamma = 0.99;
  bool double_q = true;
  TeamReward team_reward = TeamReward::kSum;
  Optimiser optimiser = Optimiser::kAdam;
  double lr = 5e-4;
  double rms_alpha = 0.99, rms_eps = 1e-5;
  double max_grad_norm = 10.0;  // 0 = off
  // Target: hard copy every target_update_every gradient steps (tau = 0), or Polyak
  // target = tau * online + (1 - tau) * target after every step (tau > 0).
  int64_t target_update_every = 200;
  double tau = 0.0;
  int block_rows = 16;  // transitions per gradient block (fixed: sets the reduction order)
  int state_dim() const { return agents * obs_dim; }
  int input_dim() const { return obs_dim + agents; }
  std::string check() const;  // empty when valid
};

// Exploration: epsilon falls linearly from start to finish over anneal_steps env steps (all envs
// together), then stays at finish.
struct EpsilonSchedule {
  double start = 1.0, finish = 0.05;
  int64_t anneal_steps = 50000;
  double at(int64_t env_steps) const;
};

struct TrainStats {
  double loss = 0;          // mean squared TD error
  double q_taken = 0;       // mean Q_tot of the taken actions
  double target = 0;        // mean TD target
  double grad_norm = 0;     // before clipping
  int64_t transitions = 0;  // in the batch
};

// One sampled batch, read in place: M transitions with agent rows [M*N, obs_dim] of obs and
// next_obs, actions and rewards [M*N], terminated [M]. A recurrent agent needs whole episodes,
// time-major (rl::EpisodeBatch): M = steps * episodes, transition t * episodes + b, and next_obs
// = obs + episodes * N rows.
struct BatchView {
  int rows = 0;      // M
  int steps = 0;     // T (whole episodes only)
  int episodes = 0;  // B (whole episodes only)
  const float* obs = nullptr;
  const float* next_obs = nullptr;
  const int32_t* actions = nullptr;
  const float* rewards = nullptr;
  const float* terminated = nullptr;
};

// The monotonic mixer: Q_tot = w2(s) . elu(sum_a q_a |W1(s)|_a + b1(s)) + V(s), with
// w2 = |hyper_w2(s)|; every weight multiplying a q_a is an absolute value, so dQ_tot/dq_a >= 0.
template <class T>
class Mixer {
 public:
  Mixer() = default;
  Mixer(nn::ParamStore<T>& store, const std::string& name, const QmixConfig& c, rng::StreamKey key);
  static void count(nn::ParamCount<T>& n, const QmixConfig& c);  // the tensors it adds
  // q: one B x 1 column per agent; state B x S. Returns B x 1.
  nn::Var forward(nn::Tape<T>& tape, std::span<const nn::Var> q, nn::Var state) const;

 private:
  int agents_ = 0, embed_ = 0;
  nn::Mlp<T> w1_, b1_, w2_, v_;
};

// Scratch of the forward-only acting path (one per row block).
struct ActWorkspace {
  nn::Workspace<float> net, cell;
};

// The per-agent Q network (MLP or recurrent, see QmixConfig), built in a store under "agent".
class AgentNet {
 public:
  AgentNet() = default;
  AgentNet(nn::ParamStore<float>& store, const QmixConfig& c, rng::StreamKey key);
  static void count(nn::ParamCount<float>& n, const QmixConfig& c);  // the tensors it adds
  // MLP: Q of `rows` input rows on the tape (x and scratch, scratch_floats(rows) floats, must
  // outlive the backward pass). With an entity input, reserve(rows) first.
  nn::Var forward(nn::Tape<float>& tape, const float* x, int rows, float* scratch) const;
  size_t scratch_floats(int64_t rows) const;
  void reserve(int64_t rows);
  // Recurrent: Q of one step; *h advances to the new state.
  nn::Var step(nn::Tape<float>& tape, nn::Var x, nn::Var* h) const;
  // Forward-only (either kind; h / h_out as in Qmix::q_values).
  nn::CMatMap<float> infer(const float* x, int rows, ActWorkspace& ws, const float* h,
                           float* h_out) const;

 private:
  QmixConfig c_;
  std::optional<gacrl::EntityInput> entities_;  // c_.entities
  nn::Mlp<float> mlp_;
  nn::Linear<float> fc1_, fc2_;
  nn::GruCell<float> gru_;
};

class Qmix {
 public:
  // Parameters from counter streams keyed by (seed, "qmix.init"); target = online.
  Qmix(const QmixConfig& config, uint64_t seed);
  ~Qmix();
  Qmix(const Qmix&) = delete;
  Qmix& operator=(const Qmix&) = delete;

  const QmixConfig& config() const { return config_; }
  // Validation's memory estimate: held = the online and the target stores (values and gradients
  // each) and the optimiser's state; saved = what save_state copies (both stores' values, the
  // optimiser's state). Not counted: the per-block tapes and gradient buffers, which begin_batch
  // sizes for the update's batch.
  static nn::NetworkBytes bytes_for(const QmixConfig& config);
  // The held bytes, measured on this object.
  int64_t allocated_bytes() const;

  // Agent inputs [rows * N, input_dim] from observations [rows * N, obs_dim].
  void build_inputs(const float* obs, int agent_rows, float* out) const;
  // Q values [rows, actions] of agent input rows of the online network; valid until ws is reused.
  // Recurrent: one step from hidden state `hidden` [rows, hidden] (nullptr = zero), the new state
  // into hidden_out [rows, hidden] (may be hidden itself).
  nn::CMatMap<float> q_values(const float* inputs, int agent_rows, ActWorkspace& ws,
                              const float* hidden = nullptr, float* hidden_out = nullptr) const;
  // epsilon-greedy over agent rows [begin, end) of a full batch (row r = e * N + i): explore when
  // key.uniform(e, i, 0) < epsilon, then the action key.below(actions, e, i, 1); otherwise
  // argmax Q (ties to the lowest action). inputs (and, recurrent, hidden [rows, hidden], advanced
  // one step in place) are full-batch pointers.
  void act_rows(int begin, int end, const float* inputs, double epsilon, rng::StreamKey key,
                int32_t* actions, ActWorkspace& ws, float* hidden = nullptr) const;

  // --- training on one batch, in fixed blocks ---
  // Sizes the blocks for a batch of `rows` transitions (allocates only when it grows).
  void begin_batch(const BatchView& batch);
  int blocks() const { return blocks_; }
  // The loss of block k into its own gradient buffer; safe to run concurrently for distinct k.
  void compute_block(int k);
  // Sums the block gradients in block order, clips, steps the optimiser, counts the step and
  // updates the target on its schedule.
  TrainStats apply();
  // Hard copy online -> target.
  void copy_to_target();
  int64_t steps() const { return steps_; }
  void set_lr(double lr);

  nn::ParamStore<float>& params() { return store_; }
  const nn::ParamStore<float>& params() const { return store_; }
  const nn::ParamStore<float>& target_params() const { return target_store_; }

  // "params/...", "target/...", "opt/...", ints "steps".
  void save_state(StateDict& dict) const;
  Status load_state(const StateDict& dict);

 private:
  struct Block;
  void compute_recurrent_block(Block& b);
  float team_reward(const float* rewards) const;  // of one transition's N rewards
  QmixConfig config_;
  nn::ParamStore<float> store_, target_store_;
  AgentNet agent_, target_agent_;
  Mixer<float> mixer_, target_mixer_;
  std::unique_ptr<nn::Adam<float>> adam_;
  std::unique_ptr<nn::Rmsprop<float>> rms_;
  BatchView batch_;
  int blocks_ = 0;
  std::vector<std::unique_ptr<Block>> block_;
  std::vector<const nn::GradBuffer<float>*> order_;  // block gradients in block order
  int64_t steps_ = 0;
};

}  // namespace mf::qmix
