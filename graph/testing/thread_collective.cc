#include "graph/testing/thread_collective.h"

#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>

namespace mf::testing {

namespace {

// One channel of every rank: the buffers of the ranks that have arrived, and a generation
// counter that wakes them when the last one has copied.
struct Rendezvous {
  explicit Rendezvous(int ranks) : in(static_cast<size_t>(ranks)), out(in.size()) {}
  std::mutex mu;
  std::condition_variable done;
  std::vector<const void*> in;
  std::vector<void*> out;
  int arrived = 0;
  uint64_t generation = 0;
};

struct Group {
  explicit Group(int n) : ranks(n) {}
  int ranks;
  std::mutex mu;
  std::deque<Rendezvous> channels;  // deque: references stay valid as it grows
  Rendezvous& channel(size_t c) {
    std::lock_guard<std::mutex> lock(mu);
    while (channels.size() <= c) channels.emplace_back(ranks);
    return channels[c];
  }
};

class ThreadChannel : public Collective::Channel {
 public:
  ThreadChannel(Rendezvous& r, int rank, int ranks) : r_(r), rank_(rank), ranks_(ranks) {}
  void allgather(const void* in, size_t bytes, void* out) override {
    std::unique_lock<std::mutex> lock(r_.mu);
    const auto me = static_cast<size_t>(rank_);
    r_.in[me] = in;
    r_.out[me] = out;
    if (++r_.arrived < ranks_) {
      const uint64_t g = r_.generation;
      r_.done.wait(lock, [&] { return r_.generation != g; });
      return;
    }
    for (size_t to = 0; to < r_.out.size(); ++to)
      for (size_t from = 0; from < r_.in.size(); ++from)
        std::memcpy(static_cast<char*>(r_.out[to]) + from * bytes, r_.in[from], bytes);
    r_.arrived = 0;
    ++r_.generation;
    r_.done.notify_all();
  }

 private:
  Rendezvous& r_;
  int rank_, ranks_;
};

class ThreadRank : public Collective {
 public:
  ThreadRank(std::shared_ptr<Group> g, int rank) : group_(std::move(g)), rank_(rank) {}
  int rank() const override { return rank_; }
  int size() const override { return group_->ranks; }
  std::unique_ptr<Channel> open_channel() override {
    return std::make_unique<ThreadChannel>(group_->channel(opened_++), rank_, group_->ranks);
  }

 private:
  std::shared_ptr<Group> group_;
  int rank_;
  size_t opened_ = 0;
};

}  // namespace

std::vector<std::shared_ptr<Collective>> thread_ranks(int ranks) {
  auto group = std::make_shared<Group>(ranks);
  std::vector<std::shared_ptr<Collective>> out;
  for (int r = 0; r < ranks; ++r) out.push_back(std::make_shared<ThreadRank>(group, r));
  return out;
}

}  // namespace mf::testing
