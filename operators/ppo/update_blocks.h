// The PPO update in fixed blocks of envs (PpoConfig::update_blocks = B > 1): each minibatch's
// rows are split by the env they come from, block k holding the rows of envs
// [k E/B, (k+1) E/B) in minibatch order; each block's loss (its rows' terms over the whole
// minibatch's row count) goes into its own gradient buffer, and the buffers are added in block
// order. The order of every sum is fixed by B alone, so any number of threads, and of processes
// owning whole blocks (set_ranks), gives the same bits. B = 1 is the one-tape update.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "graph/collective.h"
#include "operators/nn/params.h"
#include "operators/rl/rollout_buffer.h"

namespace mf::ppo {

// Runs fn(k) for k = 0 .. n-1, in any order and on any threads (the plugins pass the executor's
// threads); the default runs them in order on the calling thread.
using BlockRunner = std::function<void(int n, const std::function<void(int)>& fn)>;
inline void run_blocks_in_order(int n, const std::function<void(int)>& fn) {
  for (int k = 0; k < n; ++k) fn(k);
}

// One minibatch's sample indices split by env block (a counting sort: stable, no allocation
// once constructed). Samples are agent rows s = t E N + e N + i of a rollout of E envs and N
// agents.
class EnvBlockSplit {
 public:
  EnvBlockSplit(int blocks, int envs, int agents, int64_t max_rows)
      : blocks_(blocks),
        envs_per_block_(envs / blocks),
        agents_(agents),
        rows_per_step_(static_cast<int64_t>(envs) * agents),
        offsets_(static_cast<size_t>(blocks) + 1),
        fill_(static_cast<size_t>(blocks) + 1),
        rows_(static_cast<size_t>(max_rows)) {}

  void split(std::span<const int32_t> idx) {
    std::fill(offsets_.begin(), offsets_.end(), 0);
    for (int32_t s : idx) ++offsets_[static_cast<size_t>(block_of(s)) + 1];
    for (size_t k = 1; k < offsets_.size(); ++k) offsets_[k] += offsets_[k - 1];
    fill_ = offsets_;
    for (int32_t s : idx) rows_[static_cast<size_t>(fill_[static_cast<size_t>(block_of(s))]++)] = s;
  }
  int blocks() const { return blocks_; }
  std::span<const int32_t> rows(int k) const {
    const auto b = static_cast<size_t>(offsets_[static_cast<size_t>(k)]);
    const auto e = static_cast<size_t>(offsets_[static_cast<size_t>(k) + 1]);
    return {rows_.data() + b, e - b};
  }

 private:
  int block_of(int32_t s) const {
    const int env = static_cast<int>((s % rows_per_step_) / agents_);
    return env / envs_per_block_;
  }
  int blocks_, envs_per_block_, agents_;
  int64_t rows_per_step_;
  std::vector<int64_t> offsets_, fill_;
  std::vector<int32_t> rows_;
};

// The blocks of one network's update (a Block type with a `grads` GradBuffer built from the
// store and a std::array<double, K> `sums` of its rows' statistics), the split of the current
// minibatch and the rollout it comes from; run_minibatch calls `compute(k)` for every block through
// the runner, compute reading rollout() and rows(k).
template <class Block>
class UpdateBlocks {
 public:
  // n > 1 blocks of `store`'s layout (none for n = 1); `compute` captures only its object, so
  // that it fits std::function's inline storage and a minibatch allocates nothing.
  void make(int n, const nn::ParamStore<float>& store, std::function<void(int)> compute) {
    for (int k = 0; n > 1 && k < n; ++k) {
      blocks_.push_back(std::make_unique<Block>(store));
      grads_.push_back(&blocks_.back()->grads);
    }
    compute_ = std::move(compute);
  }
  // Data-parallel training: this process is rank `rank` of `size` (which divides the blocks). It
  // computes blocks [rank n / size, (rank + 1) n / size) of every minibatch, and `channel` then
  // gives every rank every block's gradient and sums, so that every rank adds the same n buffers
  // in block order.
  void set_ranks(int rank, int size, Collective::Channel* channel) {
    const int per = static_cast<int>(blocks_.size()) / size;
    first_block_ = rank * per;
    ranks_ = size;
    channel_ = channel;
    local_compute_ = [this](int k) { compute_(first_block_ + k); };
    const size_t bytes = block_bytes() * static_cast<size_t>(per);
    send_.resize(bytes);
    received_.resize(bytes * static_cast<size_t>(size));
  }
  // The gradient buffers' bytes (what the memory estimate adds for the blocks).
  int64_t grad_bytes() const {
    int64_t bytes = 0;
    for (const auto& b : blocks_) bytes += static_cast<int64_t>(b->grads.size() * sizeof(float));
    return bytes;
  }
  // Splits minibatch `idx` of `buffer`'s samples by env block and computes every block.
  void run_minibatch(std::span<const int32_t> idx, rl::RolloutBuffer& buffer,
                     int64_t max_minibatch_rows, const BlockRunner& run) {
    if (!split_) {
      const rl::RolloutConfig& c = buffer.config();
      split_.emplace(static_cast<int>(blocks_.size()), c.envs, c.agents, max_minibatch_rows);
    }
    split_->split(idx);
    rollout_ = &buffer;
    minibatch_rows_ = static_cast<int64_t>(idx.size());
    if (ranks_ == 1) {
      run(static_cast<int>(blocks_.size()), compute_);
      return;
    }
    const int per = static_cast<int>(blocks_.size()) / ranks_;
    run(per, local_compute_);
    exchange(per);
  }
  Block& block(int k) { return *blocks_[static_cast<size_t>(k)]; }
  const std::vector<std::unique_ptr<Block>>& blocks() const { return blocks_; }  // block order
  const std::vector<const nn::GradBuffer<float>*>& grads() const { return grads_; }
  std::span<const int32_t> rows(int k) const { return split_->rows(k); }
  rl::RolloutBuffer& rollout() const { return *rollout_; }
  int64_t minibatch_rows() const { return minibatch_rows_; }

 private:
  std::vector<std::unique_ptr<Block>> blocks_;
  std::vector<const nn::GradBuffer<float>*> grads_;  // in block order
  std::optional<EnvBlockSplit> split_;               // sized at the first minibatch
  std::function<void(int)> compute_;
  rl::RolloutBuffer* rollout_ = nullptr;
  int64_t minibatch_rows_ = 0;

  // One block's gradient floats, then its sums.
  size_t block_bytes() const {
    return blocks_.front()->grads.size() * sizeof(float) + sizeof(blocks_.front()->sums);
  }
  // This rank's `per` blocks out, every rank's in (its own come back unchanged).
  void exchange(int per) {
    const size_t bb = block_bytes(), g = blocks_.front()->grads.size() * sizeof(float);
    for (int j = 0; j < per; ++j) {
      Block& b = *blocks_[static_cast<size_t>(first_block_ + j)];
      std::byte* out = send_.data() + static_cast<size_t>(j) * bb;
      std::memcpy(out, b.grads.data(), g);
      std::memcpy(out + g, b.sums.data(), sizeof(b.sums));
    }
    channel_->allgather(send_.data(), send_.size(), received_.data());
    for (size_t k = 0; k < blocks_.size(); ++k) {
      Block& b = *blocks_[k];
      const std::byte* in = received_.data() + k * bb;
      std::memcpy(b.grads.data(), in, g);
      std::memcpy(b.sums.data(), in + g, sizeof(b.sums));
    }
  }
  int ranks_ = 1, first_block_ = 0;
  Collective::Channel* channel_ = nullptr;
  std::function<void(int)> local_compute_;
  std::vector<std::byte> send_, received_;
};

}  // namespace mf::ppo
