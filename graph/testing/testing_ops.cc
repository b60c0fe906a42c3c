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

class FeedOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    key_ = ctx.param_string("key");
    const Tensor* t = find_feed(key_);
    if (t == nullptr) return Status::error("no feed set for key '" + key_ + "'");
    ctx.out(0).copy_from(*t);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor* t = find_feed(key_);
    if (t == nullptr) return Status::error("feed '" + key_ + "' disappeared");
    if (t->shape() != ctx.out(0).shape() || t->dtype() != ctx.out(0).dtype())
      return Status::error("feed '" + key_ + "' changed shape or dtype");
    ctx.out(0).copy_from(*t);
    return Status();
  }

 private:
  std::string key_;
};

class FailOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    if (ctx.param_bool("in_open")) return Status::error(ctx.param_string("message"));
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    if (ctx.tick().tick >= ctx.param_int("at_tick"))
      return Status::error(ctx.param_string("message"));
    ctx.out(0).f32()[0] += 1.0f;
    return Status();
  }
};

class RendezvousResource : public Resource {
 public:
  std::atomic<int64_t> arrived[2] = {0, 0};
};

class ProbeOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto r = ctx.require_resource<RendezvousResource>("rendezvous");
    if (!r.ok()) return r.status();
    rv_ = r.value();
    party_ = static_cast<int>(ctx.param_int("party"));
    timeout_ = ctx.param_double("timeout_s");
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
    ctx.out_scalar(0) = static_cast<double>(me);
    return Status();
  }

 private:
  RendezvousResource* rv_ = nullptr;
  int party_ = 0;
  double timeout_ = 10.0;
  int64_t count_ = 0;
};

ParamSpec param(std::string name, ParamKind kind, nlohmann::json def, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.kind = kind;
  if (!def.is_null()) p.default_value = std::move(def);
  p.doc = std::move(doc);
  return p;
}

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
  {
    OperatorContract c;
    c.name = "testing.feed";
    c.doc = "Outputs the f32 tensor set with mf::testing::set_feed(key) (copied every tick).";
    c.outputs = {PortSpec{"out", std::string(kTypeTensorF32), {}, "the fed tensor", false}};
    c.params = {param("key", ParamKind::kString, nullptr, "feed key")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<FeedOp>()));
  }
  {
    OperatorContract c;
    c.name = "testing.feed_i32";
    c.doc = "Outputs the i32 tensor set with mf::testing::set_feed(key) (copied every tick).";
    c.outputs = {PortSpec{"out", std::string(kTypeTensorI32), {}, "the fed tensor", false}};
    c.params = {param("key", ParamKind::kString, nullptr, "feed key")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<FeedOp>()));
  }
  {
    OperatorContract c;
    c.name = "testing.fail";
    c.doc = "Fails with `message` from tick `at_tick` on (or in open when in_open).";
    c.inputs = {PortSpec{"x", std::string(kTypeTensorF32), {}, "ignored", true}};
    c.outputs = {PortSpec{"y", std::string(kTypeTensorF32), {"1", "1"}, "ticks survived", false}};
    ParamSpec at = param("at_tick", ParamKind::kInt, 0, "first failing tick (runtime counter)");
    at.min = 0;
    c.params = {at, param("message", ParamKind::kString, "injected failure", "error message"),
                param("in_open", ParamKind::kBool, false, "fail in open() instead")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<FailOp>()));
  }
  {
    ResourceContract rc;
    rc.type_key = "testing.rendezvous";
    rc.doc = "Arrival counters shared by two testing.probe nodes.";
    MF_RETURN_IF_ERROR(reg.add_resource(rc, resource_factory_of<RendezvousResource>()));
  }
  {
    OperatorContract c;
    c.name = "testing.probe";
    c.doc =
        "Concurrency probe: marks its arrival, then waits (bounded by timeout_s) until the "
        "other party has arrived in the same tick; fails if it never does. Test only: the one "
        "node body allowed to wait.";
    c.outputs = {PortSpec{"done", std::string(kTypeScalarF64), {}, "ticks completed", false}};
    ParamSpec party = param("party", ParamKind::kInt, nullptr, "0 or 1");
    party.min = 0;
    party.max = 1;
    ParamSpec timeout = param("timeout_s", ParamKind::kFloat, 10.0, "give up after this long");
    timeout.min = 0.0;
    c.params = {party, timeout};
    // Declared read: the probes only touch atomics, and a write would (rightly) be a race.
    c.resources = {ResourceUse{"rendezvous", "testing.rendezvous", Access::kRead, "counters"}};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<ProbeOp>()));
  }
  return Status();
}

}  // namespace mf::testing
