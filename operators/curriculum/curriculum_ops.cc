#include "operators/curriculum/curriculum_ops.h"

#include <string>
#include <utility>

#include "operators/curriculum/shaping.h"
#include "operators/env/env_ops.h"

namespace mf {

namespace {

using nlohmann::json;

ParamSpec param(std::string name, ParamKind kind, json def, std::optional<double> lo,
                std::optional<double> hi, std::string doc, std::vector<json> choices = {}) {
  ParamSpec p;
  p.name = std::move(name);
  p.kind = kind;
  p.default_value = std::move(def);
  p.min = lo;
  p.max = hi;
  p.choices = std::move(choices);
  p.doc = std::move(doc);
  return p;
}

PortSpec port(std::string name, std::string_view type, std::vector<std::string> shape,
              std::string doc) {
  return PortSpec{std::move(name), std::string(type), std::move(shape), std::move(doc), false};
}

ResourceUse curriculum_use(Access a, std::string doc) {
  return ResourceUse{"curriculum", "curriculum.schedule", a, std::move(doc)};
}

Result<CurriculumResource*> require_curriculum(OpenContext& ctx) {
  return ctx.require_resource<CurriculumResource>("curriculum");
}

class DecayOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto c = require_curriculum(ctx);
    if (!c.ok()) return c.status();
    cur_ = c.value();
    auto e = ctx.require_resource<SimpleSpreadResource>("env");
    if (!e.ok()) return e.status();
    env_ = &e.value()->env();
    offset_ = ctx.param_int("episode_offset");
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    cur_->set_episode(ctx.tick().episode + offset_);
    env_->set_local_ratio(cur_->local_ratio());
    ctx.out_scalar(0) = cur_->local_ratio();
    ctx.out_scalar(1) = cur_->coverage_threshold();
    return Status();
  }

 private:
  CurriculumResource* cur_ = nullptr;
  env::SimpleSpread* env_ = nullptr;
  int64_t offset_ = 0;
};

class ValuesOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto c = require_curriculum(ctx);
    if (!c.ok()) return c.status();
    cur_ = c.value();
    MetricRecord& m = ctx.out_metrics(0);
    m.clear();
    for (const auto& name : cur_->curriculum().names()) m.add(name);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    MetricRecord& m = ctx.out_metrics(0);
    const auto& v = cur_->values();
    for (size_t i = 0; i < v.size(); ++i) m.set(static_cast<int>(i), v[i]);
    return Status();
  }

 private:
  const CurriculumResource* cur_ = nullptr;
};

class ShapeRewardOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto c = require_curriculum(ctx);
    if (!c.ok()) return c.status();
    cur_ = c.value();
    params_.proximity_weight = ctx.param_double("proximity_weight");
    params_.coverage_weight = ctx.param_double("coverage_weight");
    const Tensor& r = ctx.in(0);
    const Tensor& d = ctx.in(1);
    if (r.rank() != 2 || d.shape() != r.shape())
      return Status::error("inputs 'reward' " + r.shape().to_string() + " and 'nearest' " +
                           d.shape().to_string() + " must both be [E, N]");
    n_ = static_cast<int>(r.dim(1));
    ctx.out(0).resize(DType::kF32, r.shape());
    const size_t en = static_cast<size_t>(r.numel());
    raw_.assign(en, 0.0);
    nearest_.assign(en, 0.0);
    shaped_.assign(en, 0.0);
    shape_ = r.shape();
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& r = ctx.in(0);
    const Tensor& d = ctx.in(1);
    if (r.shape() != shape_ || d.shape() != shape_)
      return Status::error("input shapes changed from " + shape_.to_string());
    const int64_t b = ctx.rows().begin, e = ctx.rows().end;
    const int64_t q0 = b * n_, q1 = e * n_;
    for (int64_t q = q0; q < q1; ++q) {
      raw_[static_cast<size_t>(q)] = r.f32()[q];
      nearest_[static_cast<size_t>(q)] = d.f32()[q];
    }
    curriculum::shape_rewards_rows(n_, b, e, nearest_.data(), raw_.data(),
                                   cur_->coverage_threshold(), params_, shaped_.data());
    float* out = ctx.out(0).f32();
    for (int64_t q = q0; q < q1; ++q) out[q] = static_cast<float>(shaped_[static_cast<size_t>(q)]);
    return Status();
  }

 private:
  const CurriculumResource* cur_ = nullptr;
  curriculum::ShapingParams params_;
  int n_ = 0;
  Shape shape_;
  std::vector<double> raw_, nearest_, shaped_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------

Status CurriculumResource::open(const ResourceContext& ctx) {
  const json& p = *ctx.params;
  json cfg = {{"kind", p.at("kind")},
              {"episodes", p.at("episodes")},
              {"local_ratio", p.at("local_ratio")},
              {"coverage_threshold", p.at("coverage_threshold")}};
  if (p.at("decay_episodes").get<double>() > 0) cfg["decay_episodes"] = p.at("decay_episodes");
  if (p.at("time_constant").get<double>() > 0) cfg["time_constant"] = p.at("time_constant");
  curriculum::CurriculumParse parsed = curriculum::Curriculum::from_json(cfg);
  if (!parsed.ok()) return Status::error("curriculum: " + parsed.error);
  curriculum_ = std::move(*parsed.value);
  final_ = p.at("mode").get<std::string>() == "final";
  local_ratio_index_ = *curriculum_.index_of("local_ratio");
  coverage_index_ = *curriculum_.index_of("coverage_threshold");
  values_.assign(curriculum_.size(), 0.0);
  refresh();
  return Status();
}

void CurriculumResource::set_episode(int64_t episode) {
  curriculum_.set_episode(episode);
  refresh();
}

void CurriculumResource::refresh() {
  if (final_) {
    for (size_t i = 0; i < values_.size(); ++i)
      values_[i] = curriculum_.schedules()[i].final_value();
  } else {
    curriculum_.values_at(curriculum_.episode(), values_.data());
  }
}

Status CurriculumResource::save_state(StateDict& out) const {
  out.ints["episode"] = curriculum_.episode();
  return Status();
}

Status CurriculumResource::load_state(const StateDict& in) {
  auto it = in.ints.find("episode");
  if (it == in.ints.end()) return Status::error("missing int 'episode'");
  set_episode(it->second);
  return Status();
}

Status register_curriculum_operators(Registry& reg) {
  {
    ResourceContract rc;
    rc.type_key = "curriculum.schedule";
    rc.doc =
        "Curriculum of local_ratio (lambda) and coverage_threshold (tau) over training "
        "episodes (spec metrics.md): linear v0 + (v1 - v0) min(1, e / decay_episodes), "
        "exponential v1 + (v0 - v1) exp(-e / time_constant), or constant. mode \"final\" "
        "always gives v1 (evaluation).";
    rc.params = {
        param("kind", ParamKind::kString, "linear", {}, {}, "schedule kind",
              {"linear", "exponential", "constant"}),
        param("episodes", ParamKind::kInt, 1500, 1, 1e12, "training run length in episodes"),
        param("local_ratio", ParamKind::kFloatArray, json::array({1.0, 0.5}), 0.0, 1.0,
              "[v0, v1] of lambda"),
        param("coverage_threshold", ParamKind::kFloatArray, json::array({0.5, 0.15}), 1e-9, 1e6,
              "[v0, v1] of tau"),
        param("decay_episodes", ParamKind::kFloat, 0.0, 0.0, 1e12,
              "E_decay of linear schedules; 0 = episodes"),
        param("time_constant", ParamKind::kFloat, 0.0, 0.0, 1e12,
              "T of exponential schedules; 0 = episodes / 5"),
        param("mode", ParamKind::kString, "train", {}, {},
              "\"train\": values at the current episode; \"final\": always v1",
              {"train", "final"})};
    MF_RETURN_IF_ERROR(reg.add_resource(rc, resource_factory_of<CurriculumResource>()));
  }
  {
    OperatorContract c;
    c.name = "curriculum.decay";
    c.doc =
        "Moves the curriculum to training episode (episode + episode_offset) and sets the "
        "env's local_ratio to the value in force. The only writer of both; run it in its own "
        "graph before \"reset\" in the schedule (offset 0), or after the episode (offset 1).";
    c.outputs = {port("local_ratio", kTypeScalarF64, {}, "lambda now in force"),
                 port("coverage_threshold", kTypeScalarF64, {}, "tau now in force")};
    c.params = {param("episode_offset", ParamKind::kInt, 0, 0, 1e12,
                      "training episode = schedule episode + episode_offset")};
    c.resources = {curriculum_use(Access::kWrite, "the curriculum to advance"),
                   ResourceUse{"env", "env.simple_spread", Access::kWrite, "receives local_ratio"}};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<DecayOp>()));
  }
  {
    OperatorContract c;
    c.name = "curriculum.values";
    c.doc =
        "The curriculum values in force as metrics named after the schedules "
        "(local_ratio, coverage_threshold), e.g. for metrics.accumulate.";
    c.outputs = {port("values", kTypeMetrics, {}, "one entry per schedule")};
    c.resources = {curriculum_use(Access::kRead, "the curriculum")};
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<ValuesOp>()));
  }
  {
    OperatorContract c;
    c.name = "curriculum.shape_reward";
    c.doc =
        "s_i = r_i + w_p (1/N) sum_l max(0, 1 - D_l / tau) + w_c (1/N) sum_l [D_l < tau], "
        "tau = the curriculum's coverage_threshold in force. Shardable.";
    c.inputs = {port("reward", kTypeTensorF32, {"E", "N"}, "raw reward r_i"),
                port("nearest", kTypeTensorF32, {"E", "N"}, "D_l per landmark")};
    c.outputs = {port("shaped", kTypeTensorF32, {"E", "N"}, "shaped reward s_i")};
    c.params = {param("proximity_weight", ParamKind::kFloat, 10.0, 0.0, 1e6, "w_p"),
                param("coverage_weight", ParamKind::kFloat, 3.0, 0.0, 1e6, "w_c")};
    c.resources = {curriculum_use(Access::kRead, "tau")};
    c.shardable = true;
    MF_RETURN_IF_ERROR(reg.add_operator(c, operator_factory_of<ShapeRewardOp>()));
  }
  return Status();
}

}  // namespace mf
