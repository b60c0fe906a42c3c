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

ParamSpec int_param(std::string name, int64_t def, int64_t lo, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.kind = ParamKind::kInt;
  p.default_value = def;
  p.min = static_cast<double>(lo);
  p.doc = std::move(doc);
  return p;
}

ParamSpec float_param(std::string name, double def, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.kind = ParamKind::kFloat;
  p.default_value = def;
  p.doc = std::move(doc);
  return p;
}

PortSpec f32(std::string name, std::vector<std::string> shape, std::string doc) {
  return PortSpec{std::move(name), std::string(kTypeTensorF32), std::move(shape), std::move(doc),
                  false};
}

class ConstantOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    Tensor& t = ctx.out(0);
    const float v = static_cast<float>(ctx.param_double("value"));
    std::fill(t.f32(), t.f32() + t.numel(), v);
    return Status();
  }
  Status process(ProcessContext&) override { return Status(); }
};

class NoiseOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    stream_ = rng::stream_id(ctx.param_string("stream"));
    scale_ = static_cast<float>(ctx.param_double("scale"));
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const auto& t = ctx.tick();
    const auto key = rng::StreamKey::make(t.seed, stream_, static_cast<uint64_t>(t.episode),
                                          static_cast<uint64_t>(t.step));
    Tensor& out = ctx.out(0);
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
  Status open(OpenContext& ctx) override { return Status(); }
  Status process(ProcessContext& ctx) override {
    const Tensor& a = ctx.in(0);
    const Tensor& b = ctx.in(1);
    Tensor& y = ctx.out(0);
    const int64_t w = y.row_size();
    for (int64_t i = ctx.rows().begin * w; i < ctx.rows().end * w; ++i)
      y.f32()[i] = a.f32()[i] + b.f32()[i];
    return Status();
  }
};

class ScaleOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    factor_ = static_cast<float>(ctx.param_double("factor"));
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(0);
    Tensor& y = ctx.out(0);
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
  Status open(OpenContext& ctx) override {
    ctx.out(0).resize(DType::kF32, ctx.in(0).shape());
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(0);
    Tensor& y = ctx.out(0);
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
  Status open(OpenContext& ctx) override {
    w_ = ctx.in(0).row_size();
    const int64_t rows = ctx.in(0).rows();
    const int64_t blocks = std::max<int64_t>(1, (rows + ctx.block_rows() - 1) / ctx.block_rows());
    partial_.assign(static_cast<size_t>(blocks * w_), 0.0);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(0);
    double* p = partial_.data() + ctx.block_index() * w_;
    std::fill(p, p + w_, 0.0);
    for (int64_t r = ctx.rows().begin; r < ctx.rows().end; ++r) {
      const float* row = x.row<float>(r);
      for (int64_t c = 0; c < w_; ++c) p[c] += row[c];
    }
    return Status();
  }
  Status finish(ProcessContext& ctx) override {
    float* out = ctx.out(0).f32();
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
  Status open(OpenContext& ctx) override {
    auto r = ctx.require_resource<AccumulatorResource>("acc");
    if (!r.ok()) return r.status();
    acc_ = r.value();
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(0);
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
  Status open(OpenContext& ctx) override {
    auto r = ctx.require_resource<AccumulatorResource>("acc");
    if (!r.ok()) return r.status();
    acc_ = r.value();
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& v = acc_->value();
    Tensor& y = ctx.out(0);
    const int64_t w = v.row_size();
    for (int64_t i = ctx.rows().begin * w; i < ctx.rows().end * w; ++i) y.f32()[i] = v.f32()[i];
    return Status();
  }

 private:
  AccumulatorResource* acc_ = nullptr;
};

class CounterOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    step_ = ctx.param_double("step");
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    count_ += step_;
    ctx.out_scalar(0) = count_;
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
  Status open(OpenContext& ctx) override {
    MetricRecord& m = ctx.out_metrics(0);
    m.clear();
    m.add("mean");
    m.add("min");
    m.add("max");
    m.add("sum");
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(0);
    double s = 0.0, lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (int64_t i = 0; i < x.numel(); ++i) {
      const double v = x.f32()[i];
      s += v;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    MetricRecord& m = ctx.out_metrics(0);
    m.set(0, x.numel() ? s / static_cast<double>(x.numel()) : 0.0);
    m.set(1, x.numel() ? lo : 0.0);
    m.set(2, x.numel() ? hi : 0.0);
    m.set(3, s);
    return Status();
  }
};

ShapeBinder rows_width_from_params() {
  return bind_from_params({{"R", "rows"}, {"W", "width"}});
}

}  // namespace

Status register_core_operators(Registry& reg) {
  {
    ResourceContract rc;
    rc.type_key = "core.accumulator";
    rc.doc = "A [rows, width] f32 tensor kept across ticks (zeros at start) and a call count.";
    rc.params = {int_param("rows", 1, 1, "rows of the stored tensor"),
                 int_param("width", 1, 1, "columns of the stored tensor")};
    MF_RETURN_IF_ERROR(reg.add_resource(rc, resource_factory_of<AccumulatorResource>()));
  }
  {
    OperatorContract c;
    c.name = "core.constant";
    c.doc = "A [rows, width] f32 tensor filled with `value` once in open().";
    c.outputs = {f32("out", {"R", "W"}, "the constant tensor")};
    c.params = {int_param("rows", 1, 1, "rows"), int_param("width", 1, 1, "columns"),
                float_param("value", 0.0, "fill value")};
    c.bind = rows_width_from_params();
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<ConstantOp>()));
  }
  {
    OperatorContract c;
    c.name = "core.noise";
    c.doc =
        "Counter-based uniform noise in [0, scale): element (r, c) of a tick is a pure "
        "function of (seed, stream, episode, step, r, c). Shardable.";
    c.outputs = {f32("out", {"R", "W"}, "uniform noise")};
    ParamSpec stream;
    stream.name = "stream";
    stream.kind = ParamKind::kString;
    stream.default_value = "core.noise";
    stream.doc = "random stream name";
    c.params = {int_param("rows", 1, 1, "rows"), int_param("width", 1, 1, "columns"), stream,
                float_param("scale", 1.0, "upper bound of the range")};
    c.shardable = true;
    c.bind = rows_width_from_params();
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<NoiseOp>()));
  }
  {
    OperatorContract c;
    c.name = "core.add";
    c.doc = "Elementwise a + b. Shardable.";
    c.inputs = {f32("a", {"R", "W"}, "first addend"), f32("b", {"R", "W"}, "second addend")};
    c.outputs = {f32("sum", {"R", "W"}, "a + b")};
    c.shardable = true;
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<AddOp>()));
  }
  {
    OperatorContract c;
    c.name = "core.scale";
    c.doc = "Elementwise factor * x. Shardable.";
    c.inputs = {f32("x", {"R", "W"}, "input")};
    c.outputs = {f32("y", {"R", "W"}, "factor * x")};
    c.params = {float_param("factor", 1.0, "multiplier")};
    c.shardable = true;
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<ScaleOp>()));
  }
  {
    OperatorContract c;
    c.name = "core.copy";
    c.doc = "Copies a tensor of any shape.";
    c.inputs = {f32("x", {}, "input (any shape)")};
    c.outputs = {f32("y", {}, "copy of x")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<CopyOp>()));
  }
  {
    OperatorContract c;
    c.name = "core.sum_rows";
    c.doc =
        "Column sums over all rows. Shardable: blocks sum their rows, finish() adds the "
        "block sums in block order, so the result does not depend on the thread count.";
    c.inputs = {f32("x", {"R", "W"}, "input")};
    c.outputs = {f32("sum", {"1", "W"}, "column sums")};
    c.shardable = true;
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<SumRowsOp>()));
  }
  {
    OperatorContract c;
    c.name = "core.accumulate";
    c.doc = "Adds x into the accumulator resource. Shardable.";
    c.inputs = {f32("x", {"R", "W"}, "values to add")};
    c.resources = {ResourceUse{"acc", "core.accumulator", Access::kWrite, "the accumulator"}};
    c.shardable = true;
    c.bind = bind_from_resource("acc", {{"R", "rows"}, {"W", "width"}});
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<AccumulateOp>()));
  }
  {
    OperatorContract c;
    c.name = "core.read_accumulator";
    c.doc = "Outputs the accumulator resource's tensor. Shardable.";
    c.outputs = {f32("value", {"R", "W"}, "the accumulated tensor")};
    c.resources = {ResourceUse{"acc", "core.accumulator", Access::kRead, "the accumulator"}};
    c.shardable = true;
    c.bind = bind_from_resource("acc", {{"R", "rows"}, {"W", "width"}});
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<ReadAccumulatorOp>()));
  }
  {
    OperatorContract c;
    c.name = "core.counter";
    c.doc = "A scalar that grows by `step` every tick (stateful; saved in the state dict).";
    c.outputs = {PortSpec{"count", std::string(kTypeScalarF64), {}, "the running count", false}};
    c.params = {float_param("step", 1.0, "increment per tick")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<CounterOp>()));
  }
  {
    OperatorContract c;
    c.name = "core.stats";
    c.doc = "Metrics mean, min, max and sum of a tensor of any shape.";
    c.inputs = {f32("x", {}, "input (any shape)")};
    c.outputs = {PortSpec{"metrics", std::string(kTypeMetrics), {}, "mean, min, max, sum", false}};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<StatsOp>()));
  }
  return Status();
}

}  // namespace mf
