// Test plugin "test_beta": the same operators as test_alpha, distinguishable by their results
// (source: y = 1..n; scale: y = factor * x + 1000; apply_gain: y = gain * x + 1000), and an
// incompatible test_beta.shift (output shape [N, 2]) for refused swaps.
#include "graph/plugin_api.h"

namespace {

using mf::Status;

constexpr mf::In kX = mf::In::f32(0, "x", "N", "input");
constexpr mf::Param<int64_t> kN = mf::int_param("n", 4, "").at_least(1);

// y has shape `out_shape` ("N", or "N, 2" for the incompatible shift).
mf::OperatorContract vector_contract(std::string name, std::string_view out_shape) {
  return mf::ContractBuilder(std::move(name), "")
      .inputs({kX})
      .outputs({mf::Out::f32(0, "y", out_shape, "output")})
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
    for (int64_t i = 0; i < x.numel(); ++i)
      ctx.out(0).f32()[i] = static_cast<float>(factor_) * x.f32()[i] + 1000.0f;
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
      return Status::error("test_beta.scale: state needs 'factor' and 'calls'");
    factor_ = f->second;
    calls_ = c->second;
    return Status();
  }

 private:
  double factor_ = 3.0;
  int64_t calls_ = 0;
};

class Shift : public mf::Operator {
 public:
  Status open(mf::OpenContext& ctx) override { return allocate(ctx); }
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
      return Status::error("test_beta.gain: state needs 'gain' and 'ticks'");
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
      ctx.out(0).f32()[i] = static_cast<float>(gain_->gain) * x.f32()[i] + 1000.0f;
    ++gain_->ticks;
    return Status();
  }

 private:
  Gain* gain_ = nullptr;
};

// y = [1, 2, ..., n], as test_alpha.source, so that whole pipelines can swap alpha for beta.
class Source : public mf::Operator {
 public:
  Status open(mf::OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(ctx.allocate_output(0));
    for (int64_t i = 0; i < ctx.out(0).numel(); ++i)
      ctx.out(0).f32()[i] = static_cast<float>(i + 1);
    return Status();
  }
  Status process(mf::ProcessContext&) override { return Status(); }
};

Status register_beta(mf::Registry& registry, const mf::PluginOwner* owner) {
  mf::OperatorContract src = vector_contract("test_beta.source", "N");
  src.inputs.clear();
  MF_RETURN_IF_ERROR(registry.add_operator(src, mf::operator_factory_of<Source>(), owner));
  MF_RETURN_IF_ERROR(registry.add_operator(vector_contract("test_beta.scale", "N"),
                                           mf::operator_factory_of<Scale>(), owner));
  MF_RETURN_IF_ERROR(registry.add_operator(vector_contract("test_beta.shift", "N, 2"),
                                           mf::operator_factory_of<Shift>(), owner));
  mf::ResourceContract rc;
  rc.type_key = "test_beta.gain";
  rc.params = mf::params_of(mf::float_param("gain", 1.0, ""));
  MF_RETURN_IF_ERROR(registry.add_resource(rc, mf::resource_factory_of<Gain>(), owner));
  mf::OperatorContract ag = vector_contract("test_beta.apply_gain", "N");
  ag.resources = {{"gain", "test_beta.gain", mf::Access::kWrite, "the gain"}};
  return registry.add_operator(ag, mf::operator_factory_of<ApplyGain>(), owner);
}

}  // namespace

MF_PLUGIN("test_beta", "1.3.0", register_beta)
