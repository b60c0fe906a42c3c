#include "operators/qmix/qmix.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <utility>

namespace mf::qmix {

std::string QmixConfig::check() const {
  if (agents <= 0 || obs_dim <= 0 || actions <= 0)
    return "agents, obs_dim and actions must be positive";
  if (hidden <= 0 || layers <= 0) return "hidden and layers must be positive";
  if (embed <= 0 || hypernet_hidden <= 0) return "embed and hypernet_hidden must be positive";
  if (hypernet_layers != 1 && hypernet_layers != 2) return "hypernet_layers must be 1 or 2";
  if (!(gamma >= 0 && gamma <= 1)) return "gamma must be in [0, 1]";
  if (!(lr >= 0)) return "lr must be >= 0";
  if (!(tau >= 0 && tau <= 1)) return "tau must be in [0, 1]";
  if (tau == 0 && target_update_every <= 0)
    return "target_update_every must be positive for hard target updates (tau = 0)";
  if (block_rows <= 0) return "block_rows must be positive";
  if (entities) {
    if (recurrent) return "an entity encoder needs the MLP agent (recurrent false)";
    if (std::string e = entities->check(); !e.empty()) return e;
  }
  return "";
}

double EpsilonSchedule::at(int64_t env_steps) const {
  return Schedule::linear(start, finish, static_cast<double>(anneal_steps)).value_at(env_steps);
}

// ---- mixer ----------------------------------------------------------------------------------

namespace {

// Xavier-uniform weights (gain 1), close to PyTorch's default Linear init that QMIX's reference
// implementations use: orthogonal init with ReLU gain makes the product of the two hypernetwork
// outputs, the gain from each q_a to Q_tot, tens of times larger, and the TD bootstrap diverges.
constexpr nn::Init kInit{nn::InitKind::kXavierUniform, 1.0};

nn::MlpConfig hyper(int in, int hidden, int layers, int out) {
  nn::MlpConfig c;
  c.in = in;
  if (layers == 2) c.hidden = {hidden};
  c.out = out;
  c.act = nn::Act::kRelu;
  c.hidden_init = c.out_init = kInit;
  return c;
}

// |x| as max(x, -x): the gradient is sign(x), +1 at 0 (ties go to the first argument).
template <class T>
nn::Var abs_of(nn::Tape<T>& tape, nn::Var x) {
  return tape.maximum(x, tape.scale(x, T(-1)));
}

}  // namespace

template <class T>
Mixer<T>::Mixer(nn::ParamStore<T>& store, const std::string& name, const QmixConfig& c,
                rng::StreamKey key)
    : agents_(c.agents), embed_(c.embed) {
  const int S = c.state_dim();
  w1_ = nn::Mlp<T>(store, name + ".hyper_w1",
                   hyper(S, c.hypernet_hidden, c.hypernet_layers, c.agents * c.embed), key);
  b1_ = nn::Mlp<T>(store, name + ".hyper_b1", hyper(S, 0, 1, c.embed), key);
  w2_ = nn::Mlp<T>(store, name + ".hyper_w2",
                   hyper(S, c.hypernet_hidden, c.hypernet_layers, c.embed), key);
  v_ = nn::Mlp<T>(store, name + ".v", hyper(S, c.embed, 2, 1), key);
}

template <class T>
void Mixer<T>::count(nn::ParamCount<T>& n, const QmixConfig& c) {
  const int S = c.state_dim();
  nn::Mlp<T>::count(n, hyper(S, c.hypernet_hidden, c.hypernet_layers, c.agents * c.embed));
  nn::Mlp<T>::count(n, hyper(S, 0, 1, c.embed));
  nn::Mlp<T>::count(n, hyper(S, c.hypernet_hidden, c.hypernet_layers, c.embed));
  nn::Mlp<T>::count(n, hyper(S, c.embed, 2, 1));
}

template <class T>
nn::Var Mixer<T>::forward(nn::Tape<T>& tape, std::span<const nn::Var> q, nn::Var state) const {
  const nn::Var w1 = abs_of(tape, w1_.forward(tape, state));  // B x N*embed
  nn::Var h = b1_.forward(tape, state);                       // B x embed
  for (int a = 0; a < agents_; ++a)
    h = tape.add(h,
                 tape.mul_col(tape.slice_cols(w1, a * embed_, embed_), q[static_cast<size_t>(a)]));
  h = tape.elu(h);
  const nn::Var w2 = abs_of(tape, w2_.forward(tape, state));  // B x embed
  return tape.add(tape.sum_cols(tape.mul(h, w2)), v_.forward(tape, state));
}

template class Mixer<float>;
template class Mixer<double>;

// ---- Qmix -----------------------------------------------------------------------------------

struct Qmix::Block {
  explicit Block(const nn::ParamStore<float>& store) : grads(store) {}
  nn::Tape<float> tape, target_tape;
  nn::GradBuffer<float> grads;
  ActWorkspace ws_online, ws_target;
  std::vector<float> in, next_in;   // agent inputs [rows*N, input_dim] ((T+1) steps, recurrent)
  std::vector<float> entities;      // the entity input's scratch (MLP agent with an encoder)
  std::vector<float> q_next;        // [N][rows]: target agent Q at the chosen next action
  std::vector<float> y;             // [rows] TD targets
  std::vector<int32_t> agent_rows;  // [N][rows]: b * N + i (recurrent: rows = episodes)
  std::vector<nn::Var> cols;
  // Recurrent only: target Q of every step [(T+1) * R, actions], its hidden state [R, hidden],
  // the zero initial state, the online Q of every step on the tape.
  std::vector<float> target_q, target_h, zero_h;
  std::vector<nn::Var> q_steps;
  int begin = 0, rows = 0;              // transitions [begin, begin + rows) (MLP)
  int first_episode = 0, episodes = 0;  // recurrent
  double loss = 0, q_taken = 0, target = 0;
};

namespace {

// Grow-only: allocates only when a larger batch than ever before arrives.
template <class T>
void ensure(std::vector<T>& v, size_t n) {
  if (v.size() < n) v.resize(n);
}

}  // namespace

namespace {

nn::MlpConfig agent_config(const QmixConfig& c) {
  nn::MlpConfig m;
  // [obs, id], or the entity encoder's mu and the id.
  m.in = c.entities ? c.entities->encoder.latent + c.agents : c.input_dim();
  m.hidden.assign(static_cast<size_t>(c.layers), c.hidden);
  m.out = c.actions;
  m.act = nn::Act::kRelu;
  m.hidden_init = kInit;
  // A small Q head: every agent starts near Q = 0 everywhere, so the first targets are the
  // rewards rather than a random network's extrapolation to far-away states (which the greedy
  // policy then chases; measured in docs/learning.md).
  m.out_init = nn::Init{nn::InitKind::kXavierUniform, 0.01};
  return m;
}

}  // namespace

void AgentNet::count(nn::ParamCount<float>& n, const QmixConfig& c) {
  if (c.entities) gacrl::EntityInput::count(n, *c.entities);
  if (!c.recurrent) return nn::Mlp<float>::count(n, agent_config(c));
  nn::Linear<float>::count(n, c.input_dim(), c.hidden);
  nn::GruCell<float>::count(n, c.hidden, c.hidden);
  nn::Linear<float>::count(n, c.hidden, c.actions);
}

AgentNet::AgentNet(nn::ParamStore<float>& store, const QmixConfig& c, rng::StreamKey key) : c_(c) {
  if (c.entities)  // the id follows the observation in the agent's input row
    entities_.emplace(store, "agent.encoder", *c.entities, c.input_dim(), c.obs_dim, c.agents, key);
  if (!c.recurrent) {
    mlp_ = nn::Mlp<float>(store, "agent", agent_config(c), key);
    return;
  }
  fc1_ = nn::Linear<float>(store, "agent.fc1", c.input_dim(), c.hidden, kInit, key);
  gru_ = nn::GruCell<float>(store, "agent.gru", c.hidden, c.hidden, key);
  fc2_ = nn::Linear<float>(store, "agent.fc2", c.hidden, c.actions, agent_config(c).out_init, key);
}

nn::Var AgentNet::forward(nn::Tape<float>& tape, const float* x, int rows, float* scratch) const {
  if (entities_) return mlp_.forward(tape, entities_->forward(tape, x, rows, scratch));
  return mlp_.forward(tape, tape.view(x, rows, c_.input_dim()));
}

size_t AgentNet::scratch_floats(int64_t rows) const {
  return entities_ ? entities_->scratch_floats(rows) : 0;
}

void AgentNet::reserve(int64_t rows) {
  if (entities_) entities_->reserve(rows);
}

nn::Var AgentNet::step(nn::Tape<float>& tape, nn::Var x, nn::Var* h) const {
  *h = gru_.forward(tape, fc1_.forward(tape, x, nn::Act::kRelu), *h);
  return fc2_.forward(tape, *h);
}

nn::CMatMap<float> AgentNet::infer(const float* x, int rows, ActWorkspace& ws, const float* h,
                                   float* h_out) const {
  if (entities_) {  // slots 5-10: the entity input; 0 and 1 are the MLP's
    const float* in = entities_->infer(x, rows, ws.net, 5);
    return mlp_.infer(nn::CMatMap<float>(in, rows, entities_->out_dim()), ws.net);
  }
  if (!c_.recurrent) return mlp_.infer(nn::CMatMap<float>(x, rows, c_.input_dim()), ws.net);
  const int H = c_.hidden;
  const size_t rh = static_cast<size_t>(rows) * H;
  float* q = ws.net.get(3, static_cast<size_t>(rows) * c_.actions);  // highest slot first
  float* x1 = ws.net.get(0, rh);
  float* h_new = ws.net.get(2, rh);
  if (h == nullptr) {
    float* zero = ws.net.get(1, rh);
    std::fill(zero, zero + rh, 0.0f);
    h = zero;
  }
  fc1_.infer(nn::CMatMap<float>(x, rows, c_.input_dim()), nn::MatMap<float>(x1, rows, H),
             nn::Act::kRelu);
  gru_.infer(nn::CMatMap<float>(x1, rows, H), nn::CMatMap<float>(h, rows, H),
             nn::MatMap<float>(h_new, rows, H), ws.cell);
  fc2_.infer(nn::CMatMap<float>(h_new, rows, H), nn::MatMap<float>(q, rows, c_.actions));
  if (h_out != nullptr) std::memcpy(h_out, h_new, sizeof(float) * rh);  // h_out may be h
  return nn::CMatMap<float>(q, rows, c_.actions);
}

namespace {
nn::RmspropConfig rmsprop_config(const QmixConfig& c) {
  nn::RmspropConfig r;
  r.lr = c.lr;
  r.alpha = c.rms_alpha;
  r.eps = c.rms_eps;
  return r;
}
}  // namespace

nn::NetworkBytes Qmix::bytes_for(const QmixConfig& c) {
  nn::ParamCount<float> n;
  AgentNet::count(n, c);
  Mixer<float>::count(n, c);
  const int64_t optimiser =
      c.optimiser == Optimiser::kAdam ? 2 : nn::Rmsprop<float>::state_copies(rmsprop_config(c));
  // Values and gradients of the online and the target store, then the optimiser's state; the
  // checkpoint holds both stores' values and the optimiser's state.
  return {n.bytes(4 + optimiser), n.saved_bytes(2 + optimiser)};
}

int64_t Qmix::allocated_bytes() const {
  return store_.allocated_bytes() + target_store_.allocated_bytes() +
         (adam_ ? adam_->allocated_bytes() : 0) + (rms_ ? rms_->allocated_bytes() : 0);
}

Qmix::Qmix(const QmixConfig& config, uint64_t seed) : config_(config) {
  const auto key = rng::StreamKey::make(seed, rng::stream_id("qmix.init"), 0, 0);
  agent_ = AgentNet(store_, config_, key);
  mixer_ = Mixer<float>(store_, "mixer", config_, key);
  target_agent_ = AgentNet(target_store_, config_, key);
  target_mixer_ = Mixer<float>(target_store_, "mixer", config_, key);
  copy_to_target();
  if (config_.optimiser == Optimiser::kAdam) {
    nn::AdamConfig a;
    a.lr = config_.lr;
    adam_ = std::make_unique<nn::Adam<float>>(store_, a);
  } else {
    rms_ = std::make_unique<nn::Rmsprop<float>>(store_, rmsprop_config(config_));
  }
}

Qmix::~Qmix() = default;

void Qmix::set_lr(double lr) {
  if (adam_) adam_->set_lr(lr);
  if (rms_) rms_->set_lr(lr);
}

void Qmix::build_inputs(const float* obs, int agent_rows, float* out) const {
  const int N = config_.agents, d = config_.obs_dim, w = config_.input_dim();
  for (int r = 0; r < agent_rows; ++r) {
    float* row = out + static_cast<int64_t>(r) * w;
    std::memcpy(row, obs + static_cast<int64_t>(r) * d, sizeof(float) * d);
    std::fill(row + d, row + w, 0.0f);
    row[d + r % N] = 1.0f;
  }
}

nn::CMatMap<float> Qmix::q_values(const float* inputs, int agent_rows, ActWorkspace& ws,
                                  const float* hidden, float* hidden_out) const {
  return agent_.infer(inputs, agent_rows, ws, hidden, hidden_out);
}

namespace {

int argmax_row(const float* q, int n) {
  int best = 0;
  for (int a = 1; a < n; ++a)
    if (q[a] > q[best]) best = a;
  return best;
}

}  // namespace

void Qmix::act_rows(int begin, int end, const float* inputs, double epsilon, rng::StreamKey key,
                    int32_t* actions, ActWorkspace& ws, float* hidden) const {
  const int N = config_.agents, A = config_.actions;
  float* h = hidden == nullptr ? nullptr : hidden + static_cast<int64_t>(begin) * config_.hidden;
  const auto q =
      q_values(inputs + static_cast<int64_t>(begin) * config_.input_dim(), end - begin, ws, h, h);
  for (int r = begin; r < end; ++r) {
    const auto e = static_cast<uint64_t>(r / N), i = static_cast<uint64_t>(r % N);
    if (epsilon > 0 && key.uniform(e, i, 0) < epsilon)
      actions[r] = static_cast<int32_t>(key.below(static_cast<uint32_t>(A), e, i, 1));
    else
      actions[r] = argmax_row(q.data() + static_cast<int64_t>(r - begin) * A, A);
  }
}

void Qmix::begin_batch(const BatchView& batch) {
  batch_ = batch;
  const int N = config_.agents, w = config_.input_dim();
  if (config_.recurrent) {
    // Blocks of whole episodes; every step of an episode stays in its block (the GRU unroll).
    const int per = config_.block_episodes, T = batch.steps;
    blocks_ = (batch.episodes + per - 1) / per;
    while (static_cast<int>(block_.size()) < blocks_)
      block_.push_back(std::make_unique<Block>(store_));
    for (int k = 0; k < blocks_; ++k) {
      Block& b = *block_[static_cast<size_t>(k)];
      b.first_episode = k * per;
      b.episodes = std::min(per, batch.episodes - b.first_episode);
      b.begin = 0;
      b.rows = T * b.episodes;
      const size_t R = static_cast<size_t>(b.episodes) * N;
      ensure(b.in, static_cast<size_t>(T + 1) * R * w);
      ensure(b.target_q, static_cast<size_t>(T + 1) * R * config_.actions);
      ensure(b.target_h, R * config_.hidden);
      if (b.zero_h.size() < R * config_.hidden) b.zero_h.assign(R * config_.hidden, 0.0f);
      ensure(b.q_steps, static_cast<size_t>(T + 1));
      ensure(b.q_next, R);
      ensure(b.y, static_cast<size_t>(T) * b.episodes);
      ensure(b.agent_rows, R);
      ensure(b.cols, static_cast<size_t>(N));
      for (int i = 0; i < N; ++i)
        for (int e = 0; e < b.episodes; ++e)
          b.agent_rows[static_cast<size_t>(i * b.episodes + e)] = e * N + i;
    }
    return;
  }
  const int B = config_.block_rows;
  blocks_ = (batch.rows + B - 1) / B;
  while (static_cast<int>(block_.size()) < blocks_) {
    auto blk = std::make_unique<Block>(store_);
    const size_t agent_rows = static_cast<size_t>(B) * N;
    blk->in.assign(agent_rows * w, 0.0f);
    blk->next_in.assign(blk->in.size(), 0.0f);
    blk->q_next.assign(agent_rows, 0.0f);
    blk->y.assign(static_cast<size_t>(B), 0.0f);
    blk->agent_rows.assign(agent_rows, 0);
    blk->cols.assign(static_cast<size_t>(N), nn::Var{});
    blk->entities.assign(std::max<size_t>(agent_.scratch_floats(agent_rows), 1), 0.0f);
    block_.push_back(std::move(blk));
  }
  agent_.reserve(static_cast<int64_t>(B) * N);  // the entity input's index, before the blocks run
  for (int k = 0; k < blocks_; ++k) {
    Block& b = *block_[static_cast<size_t>(k)];
    b.begin = k * B;
    b.rows = std::min(B, batch.rows - b.begin);
    for (int i = 0; i < N; ++i)
      for (int r = 0; r < b.rows; ++r)
        b.agent_rows[static_cast<size_t>(i * b.rows + r)] = r * N + i;
  }
}

void Qmix::compute_block(int k) {
  Block& b = *block_[static_cast<size_t>(k)];
  if (config_.recurrent) return compute_recurrent_block(b);
  const int N = config_.agents, d = config_.obs_dim, A = config_.actions, M = b.rows;
  const int64_t off = static_cast<int64_t>(b.begin) * N;
  build_inputs(batch_.obs + off * d, M * N, b.in.data());
  build_inputs(batch_.next_obs + off * d, M * N, b.next_in.data());

  // TD targets (no gradient): a* = argmax of the online Q (double Q) or of the target Q,
  // evaluated by the target agent, mixed by the target mixer on the next state.
  {
    const auto qt = target_agent_.infer(b.next_in.data(), M * N, b.ws_target, nullptr, nullptr);
    const float* choose = qt.data();
    if (config_.double_q)
      choose = agent_.infer(b.next_in.data(), M * N, b.ws_online, nullptr, nullptr).data();
    for (int r = 0; r < M * N; ++r) {
      const int a = argmax_row(choose + static_cast<int64_t>(r) * A, A);
      b.q_next[static_cast<size_t>((r % N) * M + r / N)] = qt(r, a);
    }
    nn::Tape<float>& t = b.target_tape;
    t.reset();
    for (int i = 0; i < N; ++i)
      b.cols[static_cast<size_t>(i)] = t.view(b.q_next.data() + i * M, M, 1);
    const nn::Var state = t.view(batch_.next_obs + off * d, M, N * d);
    const auto qtot = t.value(target_mixer_.forward(t, b.cols, state));
    b.target = 0;
    for (int r = 0; r < M; ++r) {
      const float team = team_reward(batch_.rewards + off + static_cast<int64_t>(r) * N);
      const float cont = 1.0f - batch_.terminated[b.begin + r];
      b.y[static_cast<size_t>(r)] = team + static_cast<float>(config_.gamma) * cont * qtot(r, 0);
      b.target += b.y[static_cast<size_t>(r)];
    }
  }

  // Online Q_tot of the taken actions and the squared TD error.
  nn::Tape<float>& t = b.tape;
  t.reset();
  const nn::Var q = agent_.forward(t, b.in.data(), M * N, b.entities.data());
  const nn::Var taken =
      t.select_cols(q, std::span<const int32_t>(batch_.actions + off, static_cast<size_t>(M) * N));
  for (int i = 0; i < N; ++i)
    b.cols[static_cast<size_t>(i)] = t.gather_rows(
        taken, std::span<const int32_t>(b.agent_rows.data() + static_cast<size_t>(i) * M,
                                        static_cast<size_t>(M)));
  const nn::Var qtot = mixer_.forward(t, b.cols, t.view(batch_.obs + off * d, M, N * d));
  const nn::Var loss = t.mse_loss(qtot, t.view(b.y.data(), M, 1));
  b.grads.zero();
  t.backward(loss, static_cast<float>(M) / static_cast<float>(batch_.rows), &b.grads);
  b.loss = static_cast<double>(t.scalar(loss)) * M;
  b.q_taken = 0;
  const auto qv = t.value(qtot);
  for (int r = 0; r < M; ++r) b.q_taken += qv(r, 0);
}

float Qmix::team_reward(const float* rewards) const {
  float team = 0;
  for (int i = 0; i < config_.agents; ++i) team += rewards[i];
  if (config_.team_reward == TeamReward::kMean) team /= static_cast<float>(config_.agents);
  return team;
}

// A block of whole episodes: the target agent unrolled forward-only over the T + 1 observations,
// the online agent unrolled on the tape (backpropagation through time), then per step t the
// double-Q target from step t + 1 and the mixed Q of the taken actions.
void Qmix::compute_recurrent_block(Block& b) {
  const int N = config_.agents, d = config_.obs_dim, A = config_.actions, H = config_.hidden;
  const int w = config_.input_dim(), T = batch_.steps, B = batch_.episodes, Bb = b.episodes;
  const int R = Bb * N;
  const auto rows_at = [&](int t) { return (static_cast<int64_t>(t) * B + b.first_episode) * N; };
  for (int t = 0; t <= T; ++t)
    build_inputs(batch_.obs + rows_at(t) * d, R, b.in.data() + static_cast<int64_t>(t) * R * w);

  const float* h = nullptr;  // zero at episode start
  for (int t = 0; t <= T; ++t) {
    const auto q = target_agent_.infer(b.in.data() + static_cast<int64_t>(t) * R * w, R,
                                       b.ws_target, h, b.target_h.data());
    std::memcpy(b.target_q.data() + static_cast<int64_t>(t) * R * A, q.data(),
                sizeof(float) * R * A);
    h = b.target_h.data();
  }

  nn::Tape<float>& tape = b.tape;
  tape.reset();
  nn::Var hv = tape.view(b.zero_h.data(), R, H);
  for (int t = 0; t <= T; ++t)
    b.q_steps[static_cast<size_t>(t)] =
        agent_.step(tape, tape.view(b.in.data() + static_cast<int64_t>(t) * R * w, R, w), &hv);

  nn::Var loss;
  b.loss = b.q_taken = b.target = 0;
  for (int t = 0; t < T; ++t) {
    const float* qt = b.target_q.data() + static_cast<int64_t>(t + 1) * R * A;
    const float* choose =
        config_.double_q ? tape.value(b.q_steps[static_cast<size_t>(t + 1)]).data() : qt;
    for (int r = 0; r < R; ++r) {
      const int a = argmax_row(choose + static_cast<int64_t>(r) * A, A);
      b.q_next[static_cast<size_t>((r % N) * Bb + r / N)] = qt[static_cast<int64_t>(r) * A + a];
    }
    nn::Tape<float>& tt = b.target_tape;
    tt.reset();
    for (int i = 0; i < N; ++i)
      b.cols[static_cast<size_t>(i)] = tt.view(b.q_next.data() + i * Bb, Bb, 1);
    const auto qtot_next = tt.value(
        target_mixer_.forward(tt, b.cols, tt.view(batch_.obs + rows_at(t + 1) * d, Bb, N * d)));
    float* y = b.y.data() + static_cast<int64_t>(t) * Bb;
    for (int e = 0; e < Bb; ++e) {
      const int64_t transition = static_cast<int64_t>(t) * B + b.first_episode + e;
      const float cont = 1.0f - batch_.terminated[transition];
      y[e] = team_reward(batch_.rewards + transition * N) +
             static_cast<float>(config_.gamma) * cont * qtot_next(e, 0);
      b.target += y[e];
    }
    const nn::Var taken = tape.select_cols(
        b.q_steps[static_cast<size_t>(t)],
        std::span<const int32_t>(batch_.actions + rows_at(t), static_cast<size_t>(R)));
    for (int i = 0; i < N; ++i)
      b.cols[static_cast<size_t>(i)] = tape.gather_rows(
          taken, std::span<const int32_t>(b.agent_rows.data() + static_cast<size_t>(i) * Bb,
                                          static_cast<size_t>(Bb)));
    const nn::Var qtot =
        mixer_.forward(tape, b.cols, tape.view(batch_.obs + rows_at(t) * d, Bb, N * d));
    const nn::Var l = tape.mse_loss(qtot, tape.view(y, Bb, 1));
    loss = loss.valid() ? tape.add(loss, l) : l;
    b.loss += static_cast<double>(tape.scalar(l)) * Bb;
    const auto qv = tape.value(qtot);
    for (int e = 0; e < Bb; ++e) b.q_taken += qv(e, 0);
  }
  b.grads.zero();
  // loss = sum over steps of the block's mean squared error; the batch loss is the mean over
  // all T * B transitions.
  tape.backward(loss, static_cast<float>(Bb) / static_cast<float>(batch_.rows), &b.grads);
}

TrainStats Qmix::apply() {
  TrainStats s;
  s.transitions = batch_.rows;
  if (batch_.rows == 0) return s;
  order_.clear();  // capacity kept: no allocation once the largest batch has been seen
  for (int k = 0; k < blocks_; ++k) {
    const Block& b = *block_[static_cast<size_t>(k)];
    order_.push_back(&b.grads);
    s.loss += b.loss;
    s.q_taken += b.q_taken;
    s.target += b.target;
  }
  s.loss /= batch_.rows;
  s.q_taken /= batch_.rows;
  s.target /= batch_.rows;
  store_.reduce_grads(order_);
  s.grad_norm = nn::grad_norm(store_);
  const double coef =
      config_.max_grad_norm > 0 ? nn::clip_coefficient(s.grad_norm, config_.max_grad_norm) : 1.0;
  if (adam_) adam_->step(static_cast<float>(coef));
  if (rms_) rms_->step(static_cast<float>(coef));
  ++steps_;
  if (config_.tau > 0) {
    const float tau = static_cast<float>(config_.tau);
    float* tv = target_store_.values();
    const float* v = store_.values();
    for (size_t i = 0; i < store_.size(); ++i) tv[i] = tau * v[i] + (1.0f - tau) * tv[i];
  } else if (steps_ % config_.target_update_every == 0) {
    copy_to_target();
  }
  return s;
}

void Qmix::copy_to_target() {
  std::memcpy(target_store_.values(), store_.values(), sizeof(float) * store_.size());
}

void Qmix::save_state(StateDict& dict) const {
  store_.save(dict, "params/");
  target_store_.save(dict, "target/");
  if (adam_) adam_->save(dict, "opt/");
  if (rms_) rms_->save(dict, "opt/");
  dict.ints["steps"] = steps_;
}

Status Qmix::load_state(const StateDict& dict) {
  MF_RETURN_IF_ERROR(store_.load(dict, "params/"));
  MF_RETURN_IF_ERROR(target_store_.load(dict, "target/"));
  if (adam_) MF_RETURN_IF_ERROR(adam_->load(dict, "opt/"));
  if (rms_) MF_RETURN_IF_ERROR(rms_->load(dict, "opt/"));
  return dict.get_int("steps", steps_);
}

}  // namespace mf::qmix
