// The plugin kit: what every algorithm plugin needs, so a new algorithm (PPO, QMIX, GACRL ...)
// writes only its networks, losses and contracts.
//   env_param / env_dependency / env_shape  the standard `env` dependency on a resource that
//                                           provides mf.env_shape, and its one-call accessor
//   NetworkResource   Resource + CounterSource with the common network parameters, the
//                     gradient-step counter (state key "gradient_steps"), the lr schedule and
//                     save/load of the counter around the derived network's state
//   NetworkOf<Net>    a NetworkResource owning one network object (its save/load done)
//   BlockWorkspaces   one workspace per fixed row block, warmed in open()
//   AgentRows         a shardable network operator's E, N, input rows and warmed workspaces
//   ShardedGradients  one gradient buffer per fixed row block, summed in block order
//   for_each_block    runs fn(k) for k = 0 .. n-1 on the executor's threads (inside an update)
//   ValueNormSource   how a critic exposes its value normaliser (see on_policy.h)
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/happens_before.h"
#include "base/schedule.h"
#include "graph/contract_builder.h"
#include "graph/env_shape.h"
#include "graph/operator.h"
#include "graph/registry.h"
#include "graph/report.h"
#include "graph/resource.h"
#include "operators/gacrl/entity_input.h"
#include "operators/nn/params.h"

namespace mf::kit {

// ---- environment shape ----------------------------------------------------------------------

// The `env` parameter naming the resource whose mf.env_shape sizes this one.
ParamSpec env_param();
// The dependency declaration for env_param (put it in ResourceContract::dependencies).
ResourceDependency env_dependency();
// The EnvShape of the resource named by `env` (a copy: a later hot swap may replace the env).
Result<EnvShape> env_shape(const ResourceContext& ctx);
// An error naming the resource unless the env's actions are discrete.
Status require_discrete_actions(const ResourceContext& ctx, const EnvShape& shape);
// The env's observation row as 2-D entities for gacrl::EntityEncoder: own velocity (type 0), own
// position (1), landmark offsets (2), other agents' offsets (3); communication slots are left
// out. The landmark and other-agent segments keep only their nearest `nearest_landmarks` /
// `nearest_agents` entities (0: all). Errors name `who`.
Result<gacrl::EntityLayout> entity_layout(const std::string& who, const EnvShape& env,
                                          int64_t nearest_landmarks, int64_t nearest_agents);
// The parameters of a network input read through the entity encoder (gacrl::EntityInput: the
// PPO actor's `encoder: "entity"`, the QMIX `agent: "entity"`), and the trunk they give over the
// env's whole observation.
inline constexpr Param<int64_t> kEntityHidden =
    int_param("entity_hidden", 64, "entity encoder: per-entity width").range(1, 4096);
inline constexpr Param<int64_t> kEntityLayers =
    int_param("entity_layers", 2, "entity encoder: per-entity layers").range(1, 16);
inline constexpr Param<int64_t> kEntityLatent =
    int_param("latent", 16, "entity encoder: the latent width the network above reads")
        .range(1, 1024);
Result<gacrl::EntityTrunk> entity_trunk(const ResourceContext& ctx, const EnvShape& env);

// The resource of `slot`, typed (the slot's type key is registered by the same plugin, so the
// cast stays inside one library); errors name the node and slot.
template <class T>
Status require_resource(const OpenContext& ctx, std::string_view slot, T*& out) {
  Result<T*> r = ctx.require_resource<T>(slot);
  if (!r.ok()) return r.status();
  out = r.value();
  return Status();
}

// A resource factory constructing R(args...) (copies of args, for each instance).
template <class R, class... A>
ResourceFactory factory_of(A... args) {
  return [=](const ResourceContext&) -> Result<std::unique_ptr<Resource>> {
    return std::unique_ptr<Resource>(std::make_unique<R>(args...));
  };
}

// E and N as bound on the node (symbols "E", "N"), checked against the env: N must be its
// agent count and the last dimension of port `obs` (symbolic, e.g. "6*N") its observation width.
Status bind_agents(const OpenContext& ctx, const EnvShape& env, const In& obs, int* E, int* N);

// ---- network resources ----------------------------------------------------------------------

// A resource owning trainable networks. Declares (network_params) env, hidden, layers, lr,
// lr_final, lr_decay_episodes, max_grad_norm and seed_offset; open() reads the env shape and
// the lr schedule and calls open_network; the state is the derived class's network state plus
// the integer "gradient_steps", which mf.counter_source reports.
class NetworkResource : public Resource, public CounterSource {
 public:
  // The common parameters; `who` names the network in the lr doc ("actor", "critic").
  static std::vector<ParamSpec> network_params(const std::string& who);
  // The common contract: type key, doc, network_params + `extra`, the env dependency, provides
  // mf.counter_source plus `extra_provides`.
  static ResourceContract contract(std::string type_key, std::string doc, const std::string& who,
                                   std::vector<ParamSpec> extra,
                                   std::vector<std::string> extra_provides = {});

  Status open(const ResourceContext& ctx) final;
  Status save_state(StateDict& out) const final;
  Status load_state(const StateDict& in) final;
  const void* find_interface(std::string_view id) const override;
  void add_counters(std::map<std::string, int64_t>& out) const final;

  void count_gradient_steps(int64_t n) { gradient_steps_ += n; }
  int64_t gradient_steps() const { return gradient_steps_; }
  // lr -> lr_final linearly over lr_decay_episodes schedule episodes (0 = constant lr).
  const Schedule& lr_schedule() const { return lr_; }
  double lr_at(int64_t episode) const { return lr_.value_at(episode); }
  const EnvShape& env() const { return env_; }
  const std::string& name() const { return name_; }
  // The pipeline seed + seed_offset: the networks' init seed.
  uint64_t init_seed() const { return init_seed_; }
  // Networks whose architecture depends on a variant (a critic's input kind): save_state writes
  // strings[key] = value; loading a state of another variant keeps the fresh network (its
  // shapes differ), logs "<what> rebuilt" and only carries the gradient-step counter over.
  void set_variant(std::string key, std::string value, std::string what) {
    variant_key_ = std::move(key);
    variant_ = std::move(value);
    variant_what_ = std::move(what);
  }

 protected:
  virtual Status open_network(const ResourceContext& ctx) = 0;
  // Called only after a successful open.
  virtual void save_network(StateDict& out) const = 0;
  virtual Status load_network(const StateDict& in) = 0;
  bool is_open() const { return open_; }

 private:
  std::string name_;
  EnvShape env_;
  Schedule lr_;
  uint64_t init_seed_ = 0;
  std::string variant_key_, variant_, variant_what_;
  int64_t gradient_steps_ = 0;
  bool open_ = false;
};

// The `memory` of a network resource's contract (validation's estimate): `bytes(ctx, env)` builds
// the network's config from the resolved parameters (ctx has params only) as open_network does,
// and gives the bytes the built network will hold with what they are ("actor network (hidden 64
// x 2 layers)"); counted as that plus ": parameters, gradients, optimiser state". A config that
// is invalid is not counted: open reports it.
using NetworkBytes = std::function<Result<MemoryPart>(const ResourceContext&, const EnvShape&)>;
std::function<std::vector<MemoryPart>(const ResourceSizing&)> network_memory(NetworkBytes bytes);

// A NetworkResource owning one network object `Net` with the save_state(out, prefix) /
// load_state(in, prefix) of operators/ppo (PpoActor, PpoCritic): open_network builds it with
// make_net(...); its state is the network's (prefix "") beside the base's counter.
template <class Net>
class NetworkOf : public NetworkResource {
 public:
  Net& net() { return *net_; }
  const Net& net() const { return *net_; }

 protected:
  template <class... A>
  void make_net(A&&... args) {
    net_ = std::make_unique<Net>(std::forward<A>(args)...);
  }
  void save_network(StateDict& out) const override { net_->save_state(out, ""); }
  Status load_network(const StateDict& in) override { return net_->load_state(in, ""); }

 private:
  std::unique_ptr<Net> net_;
};

// ---- per-block workspaces -------------------------------------------------------------------

// One workspace per fixed row block of a shardable operator (rows [k*B, (k+1)*B) of the graph
// batch, B = ctx.block_rows() capped at the row count), so concurrent blocks never share one and
// process() never allocates once open() warmed each.
template <class W>
class BlockWorkspaces {
 public:
  // `warm(W&, rows_in_block)` runs once per workspace at the full block size.
  template <class Warm>
  void open(int64_t rows, int64_t block_rows, Warm&& warm) {
    block_ = std::max<int64_t>(1, std::min(block_rows, rows));
    ws_.clear();
    ws_.resize(static_cast<size_t>((rows + block_ - 1) / block_));
    for (W& w : ws_) warm(w, block_);
  }
  size_t count() const { return ws_.size(); }
  int64_t block_rows() const { return block_; }
  W& operator[](size_t block) { return ws_[block]; }
  // The workspace of the block being processed, or an error naming the node.
  Result<W*> of(const ProcessContext& ctx) {
    const size_t b = static_cast<size_t>(ctx.block_index());
    if (b >= ws_.size())
      return Status::error(ctx.node_id() + ": row block " + std::to_string(b) + " out of range (" +
                           std::to_string(ws_.size()) + " blocks opened)");
    return &ws_[b];
  }

 private:
  int64_t block_ = 1;
  std::vector<W> ws_;
};

// ---- agent-row network operators ------------------------------------------------------------

// What a shardable operator that runs a network over the [E, N] agent rows of its batch keeps
// (PPO's act and value): E and N bound on the node and checked against the env (bind_agents),
// the network's input rows (E*N x input_dim floats, zero until process builds a block's) and
// one workspace per row block. open() warms each workspace with `warm(ws, rows)`: one run of the
// network over the first `rows` (a full block's E x N) input rows, so process never allocates.
template <class W>
class AgentRows {
 public:
  // The rows of the block being processed: envs [env_begin, env_end), agent rows [begin, end).
  struct Block {
    int env_begin = 0, env_end = 0, begin = 0, end = 0;
    W* ws = nullptr;
  };
  template <class Warm>
  Status open(const OpenContext& ctx, const EnvShape& env, const In& obs, int input_dim,
              Warm&& warm) {
    MF_RETURN_IF_ERROR(bind_agents(ctx, env, obs, &E_, &N_));
    input_.assign(static_cast<size_t>(E_) * N_ * input_dim, 0.0f);
    ws_.open(E_, ctx.block_rows(),
             [&](W& ws, int64_t envs) { warm(ws, static_cast<int>(envs) * N_); });
    return Status();
  }
  // The block of `ctx` (an error naming the node for a block open() did not make).
  Result<Block> block(const ProcessContext& ctx) {
    Result<W*> ws = ws_.of(ctx);
    if (!ws.ok()) return ws.status();
    const int eb = static_cast<int>(ctx.rows().begin), ee = static_cast<int>(ctx.rows().end);
    return Block{eb, ee, eb * N_, ee * N_, ws.value()};
  }
  float* input() { return input_.data(); }
  int envs() const { return E_; }
  int agents() const { return N_; }
  size_t blocks() const { return ws_.count(); }

 private:
  int E_ = 0, N_ = 0;
  std::vector<float> input_;
  BlockWorkspaces<W> ws_;
};

// ---- sharded gradients ----------------------------------------------------------------------

// A loss split over fixed row blocks: block k accumulates its gradient into buffer k (whichever
// thread runs it), then reduce_into sums the buffers in block order into the store's grads, so
// the result depends on the block size only, never on the thread count.
template <class T>
class ShardedGradients {
 public:
  void open(const nn::ParamStore<T>& store, size_t blocks) {
    buffers_.clear();
    buffers_.reserve(blocks);
    for (size_t b = 0; b < blocks; ++b) buffers_.emplace_back(store);
    order_.clear();
    for (const auto& g : buffers_) order_.push_back(&g);
  }
  size_t blocks() const { return buffers_.size(); }
  nn::GradBuffer<T>& block(size_t b) { return buffers_[b]; }
  void zero() {
    for (auto& g : buffers_) g.zero();
  }
  // store.grads = buffer 0 + buffer 1 + ... (block order).
  void reduce_into(nn::ParamStore<T>& store) const { store.reduce_grads(order_); }

 private:
  std::vector<nn::GradBuffer<T>> buffers_;
  std::vector<const nn::GradBuffer<T>*> order_;  // built once: reduce_into does not allocate
};

// ---- blocks inside one node ------------------------------------------------------------------

// Runs fn(k) for every block k in [0, n) on the threads of the calling executor's arena (one
// thread: in order). For work whose blocks are independent (each writes only its own buffers),
// so the result does not depend on which thread ran which block, e.g. one gradient step of a loss
// split over fixed row blocks inside an update node.
template <class Fn>
void for_each_block(int n, Fn&& fn) {
  const char to_join = 0;
  auto blocks = [&](int begin, int end) {
    for (int k = begin; k < end; ++k) fn(k);
    tsan_release(&to_join);
  };
  // For ThreadSanitizer, the hand-offs inside TBB (base/happens_before.h): this thread to each
  // block (through `blocks` itself, the one thing TBB copies into every split task) and each block
  // to the join (`to_join`: another object, so that the blocks stay unordered among themselves).
  tsan_release(&blocks);
  tbb::parallel_for(
      tbb::blocked_range<int>(0, n, 1),
      [&blocks](const tbb::blocked_range<int>& r) {
        tsan_acquire(&blocks);
        blocks(r.begin(), r.end());
      },
      tbb::simple_partitioner());
  tsan_acquire(&to_join);
}

}  // namespace mf::kit
