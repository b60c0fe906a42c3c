// Test plugin "test_alpha": test_alpha.scale (y = factor * x + offset, counts its calls),
// test_alpha.shift (y = x + 1), the resource test_alpha.gain and test_alpha.apply_gain
// (y = gain * x, counting ticks in the resource), and test_alpha.source (y = 1..n). Built twice: v1
// and, with MF_TEST_ALPHA_V2, a "rebuilt" v2 whose scale adds 0.5.
#include "graph/plugin_api.h"

#ifdef MF_TEST_ALPHA_V2
#define MF_TEST_ALPHA_VERSION "2.0.0"
#define MF_TEST_ALPHA_OFFSET 0.5f
#else
#define MF_TEST_ALPHA_VERSION "1.0.0"
#define MF_TEST_ALPHA_OFFSET 0.0f
#endif

namespace {

using mf::Status;

constexpr mf::In kX = mf::In::f32(0, "x", "N", "input");
constexpr mf::Out kY = mf::Out::f32(0, "y", "N", "output");
constexpr mf::Param<int64_t> kN = mf::int_param("n", 4, "").at_least(1);

mf::OperatorContract vector_contract(std::string name) {
  return mf::ContractBuilder(std::move(name), "")
      .inputs({kX})
      .outputs({kY})
      .params(kN)
      .bind(mf::bind_from_params({{"N", "n"}}));
}

Status allocate(mf::OpenContext& ctx) {
  if (ctx.static_output_known(0)) return ctx.allocate_output(0);
  return Status::error("output shape unknown");
}

class Scale : public mf::Operator {
 public:
  Status open(mf::OpenContext& ctx) override { return allocate(ctx); }
  Status process(mf::ProcessContext& ctx) override {
    const mf::Tensor& x = ctx.in(kX);
    mf::Tensor& y = ctx.out(kY);
    for (int64_t i = 0; i < x.numel(); ++i)
      y.f32()[i] = static_cast<float>(factor_) * x.f32()[i] + MF_TEST_ALPHA_OFFSET;
    ++calls_;
    return Status();
  }
  Status save_state(mf::StateDict& out) const override {
    out.scalars["factor"] = factor_;
    out.ints["calls"] = calls_;
    return Status();
  }
  Status load_state(const mf::StateDict& in) override {
    auto f = in.scalars.find("factor");
    auto c = in.ints.find("calls");
    if (f == in.scalars.end() || c == in.ints.end())
      return Status::error("test_alpha.scale: state needs 'factor' and 'calls'");
    factor_ = f->second;
    calls_ = c->second;
    return Status();
  }

 private:
  double factor_ = 2.0;
  int64_t calls_ = 0;
};

class Shift : public mf::Operator {
 public:
  Status open(mf::OpenContext& ctx) override { return allocate(ctx); }
  Status process(mf::ProcessContext& ctx) override {
    const mf::Tensor& x = ctx.in(kX);
    for (int64_t i = 0; i < x.numel(); ++i) ctx.out(kY).f32()[i] = x.f32()[i] + 1.0f;
    return Status();
  }
};

// y = [1, 2, ..., n]: a source for pipelines.
class Source : public mf::Operator {
 public:
  Status open(mf::OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(allocate(ctx));
    for (int64_t i = 0; i < ctx.out(kY).numel(); ++i)
      ctx.out(kY).f32()[i] = static_cast<float>(i + 1);
    return Status();
  }
  Status process(mf::ProcessContext&) override { return Status(); }
};

class Gain : public mf::Resource {
 public:
  Status open(const mf::ResourceContext& ctx) override {
    gain = ctx.param_double("gain");
    return Status();
  }
  Status save_state(mf::StateDict& out) const override {
    out.scalars["gain"] = gain;
    out.ints["ticks"] = ticks;
    return Status();
  }
  Status load_state(const mf::StateDict& in) override {
    if (!in.scalars.count("gain") || !in.ints.count("ticks"))
      return Status::error("test_alpha.gain: state needs 'gain' and 'ticks'");
    gain = in.scalars.at("gain");
    ticks = in.ints.at("ticks");
    return Status();
  }
  double gain = 1.0;
  int64_t ticks = 0;
};

class ApplyGain : public mf::Operator {
 public:
  Status open(mf::OpenContext& ctx) override {
    auto g = ctx.require_resource<Gain>("gain");
    if (!g.ok()) return g.status();
    gain_ = g.value();
    return allocate(ctx);
  }
  Status process(mf::ProcessContext& ctx) override {
    const mf::Tensor& x = ctx.in(kX);
    for (int64_t i = 0; i < x.numel(); ++i)
      ctx.out(kY).f32()[i] = static_cast<float>(gain_->gain) * x.f32()[i];
    ++gain_->ticks;
    return Status();
  }

 private:
  Gain* gain_ = nullptr;
};

Status register_alpha(mf::Registry& registry, const mf::PluginOwner* owner) {
  MF_RETURN_IF_ERROR(registry.add_operator(vector_contract("test_alpha.scale"),
                                           mf::operator_factory_of<Scale>(), owner));
  MF_RETURN_IF_ERROR(registry.add_operator(vector_contract("test_alpha.shift"),
                                           mf::operator_factory_of<Shift>(), owner));
  mf::OperatorContract src = vector_contract("test_alpha.source");
  src.inputs.clear();
  MF_RETURN_IF_ERROR(registry.add_operator(src, mf::operator_factory_of<Source>(), owner));
  mf::ResourceContract rc;
  rc.type_key = "test_alpha.gain";
  rc.params = mf::params_of(mf::float_param("gain", 1.0, ""));
  MF_RETURN_IF_ERROR(registry.add_resource(rc, mf::resource_factory_of<Gain>(), owner));
  mf::OperatorContract ag = vector_contract("test_alpha.apply_gain");
  ag.resources = {{"gain", "test_alpha.gain", mf::Access::kWrite, "the gain"}};
  return registry.add_operator(ag, mf::operator_factory_of<ApplyGain>(), owner);
}

}  // namespace

MF_PLUGIN("test_alpha", MF_TEST_ALPHA_VERSION, register_alpha)
