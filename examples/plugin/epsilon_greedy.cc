// example.epsilon_greedy: picks, per row of action values q [B, A], the best action, or with
// probability epsilon a uniformly random one (from the counter-based RNG, so the choice depends
// only on seed, episode, step and row). Its state counts the exploratory choices.
#include <cstdint>

#include "base/counter_rng.h"
#include "graph/plugin_api.h"

namespace {

class EpsilonGreedy : public mf::Operator {
 public:
  // The contract, declared once: ctx.in(kQ) reads the port the contract calls "q".
  static constexpr mf::In kQ = mf::In::f32(0, "q", "B, A", "action values");
  static constexpr mf::Out kActions = mf::Out::i32(0, "actions", "B", "chosen action per row");
  static constexpr mf::Param<double> kEpsilon =
      mf::float_param("epsilon", 0.05, "exploration probability").range(0.0, 1.0);

  static mf::OperatorContract contract() {
    return mf::ContractBuilder(
               "example.epsilon_greedy",
               "Greedy action per row of q, or a uniformly random one with probability epsilon.")
        .inputs({kQ})
        .outputs({kActions})
        .params(kEpsilon);
  }

  mf::Status open(mf::OpenContext& ctx) override {
    epsilon_ = ctx.param(kEpsilon);
    if (ctx.static_output_known(kActions)) return ctx.allocate_output(kActions);
    return mf::Status();
  }

  mf::Status process(mf::ProcessContext& ctx) override {
    const mf::Tensor& q = ctx.in(kQ);
    mf::Tensor& actions = ctx.out(kActions);
    if (actions.numel() != q.rows()) actions.resize(mf::DType::kI32, mf::Shape{q.rows()});
    const int64_t num_actions = q.row_size();
    const mf::TickInfo& t = ctx.tick();
    auto key =
        mf::rng::StreamKey::make(t.seed, mf::rng::stream_id("example.epsilon_greedy"),
                                 static_cast<uint64_t>(t.episode), static_cast<uint64_t>(t.step));
    for (int64_t r = ctx.rows().begin; r < ctx.rows().end; ++r) {
      const float* row = q.row<float>(r);
      int32_t best = 0;
      for (int64_t a = 1; a < num_actions; ++a)
        if (row[a] > row[best]) best = static_cast<int32_t>(a);
      if (key.uniform(static_cast<uint64_t>(r), 0, 0) < epsilon_) {
        best = static_cast<int32_t>(
            key.below(static_cast<uint32_t>(num_actions), static_cast<uint64_t>(r), 0, 1));
        ++explored_;
      }
      actions.i32()[r] = best;
    }
    return mf::Status();
  }

  mf::Status save_state(mf::StateDict& out) const override {
    out.ints["explored"] = explored_;
    return mf::Status();
  }
  mf::Status load_state(const mf::StateDict& in) override {
    auto it = in.ints.find("explored");
    if (it != in.ints.end()) explored_ = it->second;
    return mf::Status();
  }

 private:
  double epsilon_ = 0.0;
  int64_t explored_ = 0;
};

mf::Status register_example(mf::Registry& registry, const mf::PluginOwner* owner) {
  return registry.add_operator<EpsilonGreedy>(owner);
}

}  // namespace

MF_PLUGIN("example", "0.1.0", register_example)
