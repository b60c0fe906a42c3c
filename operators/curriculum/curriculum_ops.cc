#include "operators/curriculum/curriculum_ops.h"

#include <string>
#include <utility>

#include "operators/curriculum/shaping.h"
#include "operators/env/env_ops.h"

namespace mf {

namespace {

using nlohmann::json;

constexpr Uses curriculum_slot(Access access, std::string_view doc) {
  return {"curriculum", "curriculum.schedule", access, doc};
}

class DecayOp : public Operator {
 public:
  static constexpr Out kLocalRatio = Out::scalar(0, "local_ratio", "lambda now in force");
  static constexpr Out kCoverageThreshold =
      Out::scalar(1, "coverage_threshold", "tau now in force");
  static constexpr Param<int64_t> kEpisodeOffset =
      int_param("episode_offset", 0, "training episode = schedule episode + episode_offset")
          .range(0, 1e12);
  static constexpr Uses kCurriculum = curriculum_slot(Access::kWrite, "the curriculum to advance");
  static constexpr Uses kEnv{"env", "env.simple_spread", Access::kWrite, "receives local_ratio"};

  static OperatorContract contract() {
    return ContractBuilder(
               "curriculum.decay",
               "Moves the curriculum to training episode (episode + episode_offset) and sets the "
               "env's local_ratio to the value in force. The only writer of both; run it in its "
               "own graph before \"reset\" in the schedule (offset 0), or after the episode "
               "(offset 1).")
        .outputs({kLocalRatio, kCoverageThreshold})
        .params(kEpisodeOffset)
        .uses(kCurriculum, kEnv);
  }

  Status open(OpenContext& ctx) override {
    SimpleSpreadResource* env_res = nullptr;
    MF_RETURN_IF_ERROR(ctx.require_resource(kCurriculum, cur_));
    MF_RETURN_IF_ERROR(ctx.require_resource(kEnv, env_res));
    env_ = &env_res->env();
    offset_ = ctx.param(kEpisodeOffset);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    cur_->set_episode(ctx.tick().episode + offset_);
    env_->set_local_ratio(cur_->local_ratio());
    ctx.out_scalar(kLocalRatio) = cur_->local_ratio();
    ctx.out_scalar(kCoverageThreshold) = cur_->coverage_threshold();
    return Status();
  }

 private:
  CurriculumResource* cur_ = nullptr;
  env::SimpleSpread* env_ = nullptr;
  int64_t offset_ = 0;
};

class ValuesOp : public Operator {
 public:
  static constexpr Out kValues = Out::metrics(0, "values", "one entry per schedule");
  static constexpr Uses kCurriculum = curriculum_slot(Access::kRead, "the curriculum");

  static OperatorContract contract() {
    return ContractBuilder("curriculum.values",
                           "The curriculum values in force as metrics named after the schedules "
                           "(local_ratio, coverage_threshold), e.g. for metrics.accumulate.")
        .outputs({kValues})
        .uses(kCurriculum);
  }

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(ctx.require_resource(kCurriculum, cur_));
    MetricRecord& m = ctx.out_metrics(kValues);
    m.clear();
    for (const auto& name : cur_->curriculum().names()) m.add(name);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    MetricRecord& m = ctx.out_metrics(kValues);
    const auto& v = cur_->values();
    for (size_t i = 0; i < v.size(); ++i) m.set(static_cast<int>(i), v[i]);
    return Status();
  }

 private:
  const CurriculumResource* cur_ = nullptr;
};

class ShapeRewardOp : public Operator {
 public:
  static constexpr In kReward = In::f32(0, "reward", "E, N", "raw reward r_i");
  static constexpr In kNearest = In::f32(1, "nearest", "E, N", "D_l per landmark");
  static constexpr Out kShaped = Out::f32(0, "shaped", "E, N", "shaped reward s_i");
  static constexpr Param<double> kProximityWeight =
      float_param("proximity_weight", 10.0, "w_p").range(0.0, 1e6);
  static constexpr Param<double> kCoverageWeight =
      float_param("coverage_weight", 3.0, "w_c").range(0.0, 1e6);
  static constexpr Uses kCurriculum = curriculum_slot(Access::kRead, "tau");

  static OperatorContract contract() {
    return ContractBuilder(
               "curriculum.shape_reward",
               "s_i = r_i + w_p (1/N) sum_l max(0, 1 - D_l / tau) + w_c (1/N) sum_l [D_l < tau], "
               "tau = the curriculum's coverage_threshold in force. Shardable.")
        .inputs({kReward, kNearest})
        .outputs({kShaped})
        .params(kProximityWeight, kCoverageWeight)
        .uses(kCurriculum)
        .shardable();
  }

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(ctx.require_resource(kCurriculum, cur_));
    params_.proximity_weight = ctx.param(kProximityWeight);
    params_.coverage_weight = ctx.param(kCoverageWeight);
    const Tensor& r = ctx.in(kReward);
    const Tensor& d = ctx.in(kNearest);
    if (r.rank() != 2 || d.shape() != r.shape())
      return Status::error("inputs 'reward' " + r.shape().to_string() + " and 'nearest' " +
                           d.shape().to_string() + " must both be [E, N]");
    n_ = static_cast<int>(r.dim(1));
    ctx.out(kShaped).resize(DType::kF32, r.shape());
    const size_t en = static_cast<size_t>(r.numel());
    raw_.assign(en, 0.0);
    nearest_.assign(en, 0.0);
    shaped_.assign(en, 0.0);
    shape_ = r.shape();
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& r = ctx.in(kReward);
    const Tensor& d = ctx.in(kNearest);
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
    float* out = ctx.out(kShaped).f32();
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
    rc.params = params_of(
        choice_param("kind", "linear", {"linear", "exponential", "constant"}, "schedule kind"),
        int_param("episodes", 1500, "training run length in episodes").range(1, 1e12),
        float_array_param("local_ratio", {1.0, 0.5}, "[v0, v1] of lambda").range(0.0, 1.0),
        float_array_param("coverage_threshold", {0.5, 0.15}, "[v0, v1] of tau").range(1e-9, 1e6),
        float_param("decay_episodes", 0.0, "E_decay of linear schedules; 0 = episodes")
            .range(0.0, 1e12),
        float_param("time_constant", 0.0, "T of exponential schedules; 0 = episodes / 5")
            .range(0.0, 1e12),
        choice_param("mode", "train", {"train", "final"},
                     "\"train\": values at the current episode; \"final\": always v1"));
    MF_RETURN_IF_ERROR(reg.add_resource(rc, resource_factory_of<CurriculumResource>()));
  }
  MF_RETURN_IF_ERROR(reg.add_operator<DecayOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<ValuesOp>());
  MF_RETURN_IF_ERROR(reg.add_operator<ShapeRewardOp>());
  return Status();
}

}  // namespace mf
