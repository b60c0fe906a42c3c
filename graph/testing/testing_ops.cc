#include "graph/testing/testing_ops.h"

#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <thread>

namespace mf::testing {

namespace {

std::mutex& feed_mu() {
  static std::mutex m;
  return m;
}
std::map<std::string, Tensor>& feeds() {
  static std::map<std::string, Tensor> f;
  return f;
}

// testing.feed (f32) and testing.feed_i32: the same operator with another output type.
template <DType kDType>
class FeedOp : public Operator {
 public:
  static constexpr bool kF32 = kDType == DType::kF32;
  static constexpr Out kOut =
      kF32 ? Out::f32(0, "out", "", "the fed tensor") : Out::i32(0, "out", "", "the fed tensor");
  static constexpr Param<std::string> kKey = string_param("key", "", "feed key").required();

  static OperatorContract contract() {
    return ContractBuilder(kF32 ? "testing.feed" : "testing.feed_i32",
                           std::string("Outputs the ") + (kF32 ? "f32" : "i32") +
                               " tensor set with mf::testing::set_feed(key) (copied every tick).")
        .outputs({kOut})
        .params(kKey);
  }

  Status open(OpenContext& ctx) override {
    key_ = ctx.param(kKey);
    const Tensor* t = find_feed(key_);
    if (t == nullptr) return Status::error("no feed set for key '" + key_ + "'");
    ctx.out(kOut).copy_from(*t);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor* t = find_feed(key_);
    if (t == nullptr) return Status::error("feed '" + key_ + "' disappeared");
    Tensor& out = ctx.out(kOut);
    if (t->shape() != out.shape() || t->dtype() != out.dtype())
      return Status::error("feed '" + key_ + "' changed shape or dtype");
    out.copy_from(*t);
    return Status();
  }

 private:
  std::string key_;
};

class FailOp : public Operator {
 public:
  static constexpr In kX = In::f32(0, "x", "", "ignored").optional();
  static constexpr Out kY = Out::f32(0, "y", "1, 1", "ticks survived");
  static constexpr Param<int64_t> kAtTick =
      int_param("at_tick", 0, "first failing tick (runtime counter)").at_least(0);
  static constexpr Param<std::string> kMessage =
      string_param("message", "injected failure", "error message");
  static constexpr Param<bool> kInOpen = bool_param("in_open", false, "fail in open() instead");

  static OperatorContract contract() {
    return ContractBuilder("testing.fail",
                           "Fails with `message` from tick `at_tick` on (or in open when in_open).")
        .inputs({kX})
        .outputs({kY})
        .params(kAtTick, kMessage, kInOpen);
  }

  Status open(OpenContext& ctx) override {
    message_ = ctx.param(kMessage);
    at_tick_ = ctx.param(kAtTick);
    if (ctx.param(kInOpen)) return Status::error(message_);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    if (ctx.tick().tick >= at_tick_) return Status::error(message_);
    ctx.out(kY).f32()[0] += 1.0f;
    return Status();
  }

 private:
  std::string message_;
  int64_t at_tick_ = 0;
};

class RendezvousResource : public Resource {
 public:
  std::atomic<int64_t> arrived[2] = {0, 0};
};

class ProbeOp : public Operator {
 public:
  static constexpr Out kDone = Out::scalar(0, "done", "ticks completed");
  static constexpr Param<int64_t> kParty = int_param("party", 0, "0 or 1").range(0, 1).required();
  static constexpr Param<double> kTimeout =
      float_param("timeout_s", 10.0, "give up after this long").at_least(0.0);
  // Declared read: the probes only touch atomics, and a write would (rightly) be a race.
  static constexpr Uses kRendezvous{"rendezvous", "testing.rendezvous", Access::kRead, "counters"};

  static OperatorContract contract() {
    return ContractBuilder(
               "testing.probe",
               "Concurrency probe: marks its arrival, then waits (bounded by timeout_s) until the "
               "other party has arrived in the same tick; fails if it never does. Test only: the "
               "one node body allowed to wait.")
        .outputs({kDone})
        .params(kParty, kTimeout)
        .uses(kRendezvous);
  }

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(ctx.require_resource(kRendezvous, rv_));
    party_ = static_cast<int>(ctx.param(kParty));
    timeout_ = ctx.param(kTimeout);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const int64_t me = ++count_;
    rv_->arrived[party_].store(me, std::memory_order_release);
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                              std::chrono::duration<double>(timeout_));
    while (rv_->arrived[1 - party_].load(std::memory_order_acquire) < me) {
      if (std::chrono::steady_clock::now() > deadline)
        return Status::error("probe party " + std::to_string(party_) +
                             ": the other probe did not start while this one ran (no overlap)");
      std::this_thread::yield();
    }
    ctx.out_scalar(kDone) = static_cast<double>(me);
    return Status();
  }

 private:
  RendezvousResource* rv_ = nullptr;
  int party_ = 0;
  double timeout_ = 10.0;
  int64_t count_ = 0;
};

}  // namespace

void set_feed(const std::string& key, const Tensor& t) {
  std::lock_guard<std::mutex> lock(feed_mu());
  feeds()[key] = t;
}

const Tensor* find_feed(const std::string& key) {
  std::lock_guard<std::mutex> lock(feed_mu());
  auto it = feeds().find(key);
  return it == feeds().end() ? nullptr : &it->second;
}

Status register_testing_operators(Registry& reg) {
  MF_RETURN_IF_ERROR(reg.add_operator<FeedOp<DType::kF32>>());
  MF_RETURN_IF_ERROR(reg.add_operator<FeedOp<DType::kI32>>());
  MF_RETURN_IF_ERROR(reg.add_operator<FailOp>());
  {
    ResourceContract rc;
    rc.type_key = "testing.rendezvous";
    rc.doc = "Arrival counters shared by two testing.probe nodes.";
    MF_RETURN_IF_ERROR(reg.add_resource(rc, resource_factory_of<RendezvousResource>()));
  }
  return reg.add_operator<ProbeOp>();
}

}  // namespace mf::testing
