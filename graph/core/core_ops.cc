#include "graph/core/core_ops.h"

#include <algorithm>
#include <limits>

#include "base/counter_rng.h"

namespace mf {

using nlohmann::json;

Status AccumulatorResource::open(const ResourceContext& ctx) {
  value_.resize(DType::kF32, Shape{ctx.param_int("rows"), ctx.param_int("width")});
  value_.fill_zero();
  count_ = 0;
  return Status();
}

Status AccumulatorResource::save_state(StateDict& out) const {
  out.tensors["value"] = value_;
  out.ints["count"] = count_;
  return Status();
}

Status AccumulatorResource::load_state(const StateDict& in) {
  auto it = in.tensors.find("value");
  if (it == in.tensors.end()) return Status::error("missing tensor 'value'");
  if (it->second.shape() != value_.shape())
    return Status::error("tensor 'value' has shape " + it->second.shape().to_string() +
                         ", expected " + value_.shape().to_string());
  value_.copy_from(it->second);
  auto c = in.ints.find("count");
  count_ = c == in.ints.end() ? 0 : c->second;
  return Status();
}

namespace {

// Operators whose [rows, width] output shape comes from their own parameters.
constexpr Param<int64_t> kRows = int_param("rows", 1, "rows").at_least(1);
constexpr Param<int64_t> kWidth = int_param("width", 1, "columns").at_least(1);

ShapeBinder rows_width_from_params() {
  return bind_from_params({{"R", "rows"}, {"W", "width"}});
}

constexpr Uses accumulator_slot(Access access) {
  return {"acc", "core.accumulator", access, "the accumulator"};
}

ShapeBinder rows_width_from_accumulator() {
  return bind_from_resource("acc", {{"R", "rows"}, {"W", "width"}});
}

class ConstantOp : public Operator {
 public:
  static constexpr Out kOut = Out::f32(0, "out", "R, W", "the constant tensor");
  static constexpr Param<double> kValue = float_param("value", 0.0, "fill value");

  static OperatorContract contract() {
    return ContractBuilder("core.constant",
                           "A [rows, width] f32 tensor filled with `value` once in open().")
        .outputs({kOut})
        .params(kRows, kWidth, kValue)
        .bind(rows_width_from_params());
  }

  Status open(OpenContext& ctx) override {
    Tensor& t = ctx.out(kOut);
    const float v = static_cast<float>(ctx.param(kValue));
    std::fill(t.f32(), t.f32() + t.numel(), v);
    return Status();
  }
  Status process(ProcessContext&) override { return Status(); }
};

class NoiseOp : public Operator {
 public:
  static constexpr Out kOut = Out::f32(0, "out", "R, W", "uniform noise");
  static constexpr Param<std::string> kStream =
      string_param("stream", "core.noise", "random stream name");
  static constexpr Param<double> kScale = float_param("scale", 1.0, "upper bound of the range");

  static OperatorContract contract() {
    return ContractBuilder("core.noise",
                           "Counter-based uniform noise in [0, scale): element (r, c) of a tick is "
                           "a pure function of (seed, stream, episode, step, r, c). Shardable.")
        .outputs({kOut})
        .params(kRows, kWidth, kStream, kScale)
        .shardable()
        .bind(rows_width_from_params());
  }

  Status open(OpenContext& ctx) override {
    stream_ = rng::stream_id(ctx.param(kStream));
    scale_ = static_cast<float>(ctx.param(kScale));
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const auto& t = ctx.tick();
    const auto key = rng::StreamKey::make(t.seed, stream_, static_cast<uint64_t>(t.episode),
                                          static_cast<uint64_t>(t.step));
    Tensor& out = ctx.out(kOut);
    const int64_t w = out.row_size();
    for (int64_t r = ctx.rows().begin; r < ctx.rows().end; ++r) {
      float* row = out.row<float>(r);
      for (int64_t c = 0; c < w; ++c)
        row[c] = scale_ * key.uniform_f(static_cast<uint64_t>(r), static_cast<uint64_t>(c), 0);
    }
    return Status();
  }

 private:
  uint64_t stream_ = 0;
  float scale_ = 1.0f;
};

class AddOp : public Operator {
 public:
  static constexpr In kA = In::f32(0, "a", "R, W", "first addend");
  static constexpr In kB = In::f32(1, "b", "R, W", "second addend");
  static constexpr Out kSum = Out::f32(0, "sum", "R, W", "a + b");

  static OperatorContract contract() {
    return ContractBuilder("core.add", "Elementwise a + b. Shardable.")
        .inputs({kA, kB})
        .outputs({kSum})
        .shardable();
  }

  Status open(OpenContext& ctx) override { return Status(); }
  Status process(ProcessContext& ctx) override {
    const Tensor& a = ctx.in(kA);
    const Tensor& b = ctx.in(kB);
    Tensor& y = ctx.out(kSum);
    const int64_t w = y.row_size();
    for (int64_t i = ctx.rows().begin * w; i < ctx.rows().end * w; ++i)
      y.f32()[i] = a.f32()[i] + b.f32()[i];
    return Status();
  }
};

class ScaleOp : public Operator {
 public:
  static constexpr In kX = In::f32(0, "x", "R, W", "input");
  static constexpr Out kY = Out::f32(0, "y", "R, W", "factor * x");
  static constexpr Param<double> kFactor = float_param("factor", 1.0, "multiplier");

  static OperatorContract contract() {
    return ContractBuilder("core.scale", "Elementwise factor * x. Shardable.")
        .inputs({kX})
        .outputs({kY})
        .params(kFactor)
        .shardable();
  }

  Status open(OpenContext& ctx) override {
    factor_ = static_cast<float>(ctx.param(kFactor));
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(kX);
    Tensor& y = ctx.out(kY);
    const int64_t w = y.row_size();
    for (int64_t i = ctx.rows().begin * w; i < ctx.rows().end * w; ++i)
      y.f32()[i] = factor_ * x.f32()[i];
    return Status();
  }

 private:
  float factor_ = 1.0f;
};

class CopyOp : public Operator {
 public:
  static constexpr In kX = In::f32(0, "x", "", "input (any shape)");
  static constexpr Out kY = Out::f32(0, "y", "", "copy of x");

  static OperatorContract contract() {
    return ContractBuilder("core.copy", "Copies a tensor of any shape.").inputs({kX}).outputs({kY});
  }

  Status open(OpenContext& ctx) override {
    ctx.out(kY).resize(DType::kF32, ctx.in(kX).shape());
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(kX);
    Tensor& y = ctx.out(kY);
    if (y.shape() != x.shape())
      return Status::error("input shape changed from " + y.shape().to_string() + " to " +
                           x.shape().to_string());
    std::copy(x.f32(), x.f32() + x.numel(), y.f32());
    return Status();
  }
};

// Column sums over rows; each block sums its rows in order, finish() adds blocks in order.
class SumRowsOp : public Operator {
 public:
  static constexpr In kX = In::f32(0, "x", "R, W", "input");
  static constexpr Out kSum = Out::f32(0, "sum", "1, W", "column sums");

  static OperatorContract contract() {
    return ContractBuilder("core.sum_rows",
                           "Column sums over all rows. Shardable: blocks sum their rows, finish() "
                           "adds the block sums in block order, so the result does not depend on "
                           "the thread count.")
        .inputs({kX})
        .outputs({kSum})
        .shardable();
  }

  Status open(OpenContext& ctx) override {
    w_ = ctx.in(kX).row_size();
    const int64_t rows = ctx.in(kX).rows();
    const int64_t blocks = std::max<int64_t>(1, (rows + ctx.block_rows() - 1) / ctx.block_rows());
    partial_.assign(static_cast<size_t>(blocks * w_), 0.0);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(kX);
    double* p = partial_.data() + ctx.block_index() * w_;
    std::fill(p, p + w_, 0.0);
    for (int64_t r = ctx.rows().begin; r < ctx.rows().end; ++r) {
      const float* row = x.row<float>(r);
      for (int64_t c = 0; c < w_; ++c) p[c] += row[c];
    }
    return Status();
  }
  Status finish(ProcessContext& ctx) override {
    float* out = ctx.out(kSum).f32();
    const int64_t blocks = ctx.num_blocks();
    for (int64_t c = 0; c < w_; ++c) {
      double s = 0.0;
      for (int64_t b = 0; b < blocks; ++b) s += partial_[static_cast<size_t>(b * w_ + c)];
      out[c] = static_cast<float>(s);
    }
    return Status();
  }

 private:
  int64_t w_ = 0;
  std::vector<double> partial_;
};

class AccumulateOp : public Operator {
 public:
  static constexpr In kX = In::f32(0, "x", "R, W", "values to add");
  static constexpr Uses kAcc = accumulator_slot(Access::kWrite);

  static OperatorContract contract() {
    return ContractBuilder("core.accumulate", "Adds x into the accumulator resource. Shardable.")
        .inputs({kX})
        .uses(kAcc)
        .shardable()
        .bind(rows_width_from_accumulator());
  }

  Status open(OpenContext& ctx) override { return ctx.require_resource(kAcc, acc_); }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(kX);
    Tensor& v = acc_->value();
    const int64_t w = v.row_size();
    for (int64_t i = ctx.rows().begin * w; i < ctx.rows().end * w; ++i) v.f32()[i] += x.f32()[i];
    return Status();
  }
  Status finish(ProcessContext&) override {
    ++acc_->count();
    return Status();
  }

 private:
  AccumulatorResource* acc_ = nullptr;
};

class ReadAccumulatorOp : public Operator {
 public:
  static constexpr Out kValue = Out::f32(0, "value", "R, W", "the accumulated tensor");
  static constexpr Uses kAcc = accumulator_slot(Access::kRead);

  static OperatorContract contract() {
    return ContractBuilder("core.read_accumulator",
                           "Outputs the accumulator resource's tensor. Shardable.")
        .outputs({kValue})
        .uses(kAcc)
        .shardable()
        .bind(rows_width_from_accumulator());
  }

  Status open(OpenContext& ctx) override { return ctx.require_resource(kAcc, acc_); }
  Status process(ProcessContext& ctx) override {
    const Tensor& v = acc_->value();
    Tensor& y = ctx.out(kValue);
    const int64_t w = v.row_size();
    for (int64_t i = ctx.rows().begin * w; i < ctx.rows().end * w; ++i) y.f32()[i] = v.f32()[i];
    return Status();
  }

 private:
  AccumulatorResource* acc_ = nullptr;
};

class CounterOp : public Operator {
 public:
  static constexpr Out kCount = Out::scalar(0, "count", "the running count");
  static constexpr Param<double> kStep = float_param("step", 1.0, "increment per tick");

  static OperatorContract contract() {
    return ContractBuilder(
               "core.counter",
               "A scalar that grows by `step` every tick (stateful; saved in the state dict).")
        .outputs({kCount})
        .params(kStep);
  }

  Status open(OpenContext& ctx) override {
    step_ = ctx.param(kStep);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    count_ += step_;
    ctx.out_scalar(kCount) = count_;
    return Status();
  }
  Status save_state(StateDict& out) const override {
    out.scalars["count"] = count_;
    return Status();
  }
  Status load_state(const StateDict& in) override {
    auto it = in.scalars.find("count");
    count_ = it == in.scalars.end() ? 0.0 : it->second;
    return Status();
  }

 private:
  double step_ = 1.0;
  double count_ = 0.0;
};

class StatsOp : public Operator {
 public:
  static constexpr In kX = In::f32(0, "x", "", "input (any shape)");
  static constexpr Out kMetrics = Out::metrics(0, "metrics", "mean, min, max, sum");

  static OperatorContract contract() {
    return ContractBuilder("core.stats", "Metrics mean, min, max and sum of a tensor of any shape.")
        .inputs({kX})
        .outputs({kMetrics});
  }

  Status open(OpenContext& ctx) override {
    MetricRecord& m = ctx.out_metrics(kMetrics);
    m.clear();
    m.add("mean");
    m.add("min");
    m.add("max");
    m.add("sum");
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(kX);
    double s = 0.0, lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (int64_t i = 0; i < x.numel(); ++i) {
      const double v = x.f32()[i];
      s += v;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    MetricRecord& m = ctx.out_metrics(kMetrics);
    m.set(0, x.numel() ? s / static_cast<double>(x.numel()) : 0.0);
    m.set(1, x.numel() ? lo : 0.0);
    m.set(2, x.numel() ? hi : 0.0);
    m.set(3, s);
    return Status();
  }
};

}  // namespace

Status register_core_operators(Registry& reg) {
  {
    ResourceContract rc;
    rc.type_key = "core.accumulator";
    rc.doc = "A [rows, width] f32 tensor kept across ticks (zeros at start) and a call count.";
    rc.params = params_of(int_param("rows", 1, "rows of the stored tensor").at_least(1),
                          int_param("width", 1, "columns of the stored tensor").at_least(1));
    MF_RETURN_IF_ERROR(reg.add_resource(rc, resource_factory_of<AccumulatorResource>()));
  }
  MF_RETURN_IF_ERROR(reg.add_operator<ConstantOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<NoiseOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<AddOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<ScaleOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<CopyOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<SumRowsOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<AccumulateOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<ReadAccumulatorOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<CounterOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<StatsOp>());
  return Status();
}

}  // namespace mf
