#include "operators/metrics/metrics_ops.h"

#include <cstdio>
#include <cstring>
#include <memory>
#include <utility>

#include "graph/runtime.h"
#include "operators/metrics/results_table.h"
#include "operators/metrics/statistics.h"

namespace mf {

namespace {

using nlohmann::json;

constexpr int kKeyColumns = 2;  // episode, env

class AccumulateOp : public Operator {
 public:
  static constexpr In kGlobal = In::f32(0, "global_reward", "E", "G (env.step)");
  static constexpr In kLocal = In::f32(1, "local_reward", "E, N", "C_i (env.step)");
  static constexpr In kColliding =
      In::i32(2, "colliding_pairs", "E", "colliding agent pairs (env.step)");
  static constexpr In kNearest = In::f32(3, "nearest", "E, N", "D_l (env.step)");
  static constexpr In kTruncated = In::i32(4, "truncated", "E", "episode end flags (env.step)");
  static constexpr In kShaped =
      In::f32(5, "shaped", "E, N", "shaped reward (for shaped_return)").optional();
  static constexpr In kCurriculum =
      In::metrics(6, "curriculum", "curriculum values in force (logged columns)").optional();
  static constexpr In kExtra =
      In::metrics(7, "extra", "further columns, e.g. exploration coefficients").optional();
  static constexpr Param<double> kReportLocalRatio =
      float_param("report_local_ratio", 0.5, "lambda of raw_return / team_return").range(0.0, 1.0);
  static constexpr Param<double> kCoveredRadius =
      float_param("covered_radius", 0.1, "radius of landmarks_covered").range(0.0, 10.0);
  static constexpr Param<double> kCoveredRadiusTau =
      float_param("covered_radius_tau", 0.15, "radius of landmarks_covered_tau").range(0.0, 10.0);
  static constexpr Uses kLog{"log", "metrics.episode_log", Access::kWrite,
                             "receives finished episodes"};

  static OperatorContract contract() {
    return ContractBuilder(
               "metrics.accumulate",
               "Accumulates every metric of metrics.md per env and step (rows reset at step 0 of "
               "each episode); at an env's truncating step appends its finished episode to the log "
               "(in env order, serially in finish()). Raw returns use report_local_ratio whatever "
               "the training lambda. The running sums are not saved in state dicts: checkpoint at "
               "episode boundaries. Shardable.")
        .inputs({kGlobal, kLocal, kColliding, kNearest, kTruncated, kShaped, kCurriculum, kExtra})
        .params(kReportLocalRatio, kCoveredRadius, kCoveredRadiusTau)
        .uses(kLog)
        .shardable();
  }

  Status open(OpenContext& ctx) override {
    MF_RETURN_IF_ERROR(ctx.require_resource(kLog, log_));
    const Tensor& g = ctx.in(kGlobal);
    const Tensor& l = ctx.in(kLocal);
    if (g.rank() != 1 || l.rank() != 2 || l.dim(0) != g.dim(0))
      return Status::error("'global_reward' " + g.shape().to_string() + " and 'local_reward' " +
                           l.shape().to_string() + " must be [E] and [E, N]");
    envs_ = static_cast<int>(g.dim(0));
    agents_ = static_cast<int>(l.dim(1));
    MF_RETURN_IF_ERROR(check_shapes(ctx));
    metrics::AccumulatorOptions o;
    o.report_local_ratio = ctx.param(kReportLocalRatio);
    o.covered_radius = ctx.param(kCoveredRadius);
    o.covered_radius_tau = ctx.param(kCoveredRadiusTau);
    acc_ = std::make_unique<metrics::EpisodeAccumulator>(envs_, agents_, o);
    const size_t e = static_cast<size_t>(envs_), en = e * static_cast<size_t>(agents_);
    global_.assign(e, 0.0);
    local_.assign(en, 0.0);
    nearest_.assign(en, 0.0);
    shaped_.assign(en, 0.0);
    std::vector<std::string> cols = {"episode", "env"};
    for (metrics::Metric m : metrics::all_metrics()) cols.emplace_back(metrics::metric_name(m));
    cols.emplace_back("env_steps");
    for (const In* k : {&kCurriculum, &kExtra}) {
      if (!ctx.has_input(*k)) continue;
      for (const auto& [name, v] : ctx.in_metrics(*k).entries()) cols.push_back(name);
    }
    return log_->set_columns(cols, kKeyColumns);
  }

  Status process(ProcessContext& ctx) override {
    MF_RETURN_IF_ERROR(check_shapes(ctx));
    const int b = static_cast<int>(ctx.rows().begin), e = static_cast<int>(ctx.rows().end);
    if (ctx.tick().step == 0) acc_->reset_rows(b, e);
    const float* g = ctx.in(kGlobal).f32();
    const float* l = ctx.in(kLocal).f32();
    const float* d = ctx.in(kNearest).f32();
    const bool shaped = ctx.has_input(kShaped);
    const float* s = shaped ? ctx.in(kShaped).f32() : nullptr;
    for (int r = b; r < e; ++r) global_[static_cast<size_t>(r)] = g[r];
    const size_t q0 = static_cast<size_t>(b) * agents_, q1 = static_cast<size_t>(e) * agents_;
    for (size_t q = q0; q < q1; ++q) {
      local_[q] = l[q];
      nearest_[q] = d[q];
      if (shaped) shaped_[q] = s[q];
    }
    metrics::StepOutputs out;
    out.global = global_.data();
    out.local = local_.data();
    out.colliding_pairs = ctx.in(kColliding).i32();
    out.nearest = nearest_.data();
    out.shaped = shaped ? shaped_.data() : nullptr;
    acc_->add_step_rows(b, e, out);
    return Status();
  }

  // Serially after every block: finished episodes go to the log in env order.
  Status finish(ProcessContext& ctx) override {
    const int32_t* trunc = ctx.in(kTruncated).i32();
    for (int e = 0; e < envs_; ++e) {
      if (trunc[e] == 0) continue;
      const metrics::EpisodeMetrics m = acc_->result(e);
      double* row = log_->append_row();
      size_t c = 0;
      row[c++] = static_cast<double>(ctx.tick().episode);
      row[c++] = static_cast<double>(e);
      for (metrics::Metric k : metrics::all_metrics()) row[c++] = metrics::metric_value(m, k);
      row[c++] = static_cast<double>(m.steps);
      for (const In* k : {&kCurriculum, &kExtra}) {
        if (!ctx.has_input(*k)) continue;
        for (const auto& [name, v] : ctx.in_metrics(*k).entries()) row[c++] = v;
      }
      acc_->reset_rows(e, e + 1);
    }
    return Status();
  }

 private:
  Status check_shapes(const NodeContext& ctx) const {
    const Shape e{envs_}, en{envs_, agents_};
    struct Want {
      const In* port;
      const Shape* shape;
    };
    for (Want w : {Want{&kGlobal, &e}, Want{&kLocal, &en}, Want{&kColliding, &e},
                   Want{&kNearest, &en}, Want{&kTruncated, &e}, Want{&kShaped, &en}}) {
      if (!ctx.has_input(*w.port)) continue;
      if (ctx.in(*w.port).shape() != *w.shape)
        return Status::error("input '" + std::string(w.port->name) + "' has shape " +
                             ctx.in(*w.port).shape().to_string() + ", expected " +
                             w.shape->to_string());
    }
    return Status();
  }

  EpisodeLogResource* log_ = nullptr;
  std::unique_ptr<metrics::EpisodeAccumulator> acc_;
  int envs_ = 0;
  int agents_ = 0;
  std::vector<double> global_, local_, nearest_, shaped_;
};

std::string number(double v, int precision) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", precision, v);
  return buf;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

Status EpisodeLogResource::open(const ResourceContext& ctx) {
  reserve_rows_ = ctx.param_int("reserve_rows");
  return Status();
}

Status EpisodeLogResource::set_columns(const std::vector<std::string>& columns, int key_columns) {
  if (!columns_.empty()) {
    if (columns_ != columns || key_columns_ != key_columns)
      return Status::error(
          "the episode log already has different columns (two accumulators "
          "with different inputs share it)");
    return Status();
  }
  columns_ = columns;
  key_columns_ = key_columns;
  data_.reserve(static_cast<size_t>(reserve_rows_) * columns_.size());
  return Status();
}

double* EpisodeLogResource::append_row() {
  data_.resize(data_.size() + columns_.size(), 0.0);
  ++rows_;
  return data_.data() + data_.size() - columns_.size();
}

int EpisodeLogResource::column_index(const std::string& name) const {
  for (size_t i = 0; i < columns_.size(); ++i)
    if (columns_[i] == name) return static_cast<int>(i);
  return -1;
}

Status EpisodeLogResource::save_state(StateDict& out) const {
  std::string names;
  for (size_t i = 0; i < columns_.size(); ++i) names += (i ? "," : "") + columns_[i];
  out.strings["columns"] = names;
  out.ints["key_columns"] = key_columns_;
  Tensor t(DType::kI32, Shape{rows_, static_cast<int64_t>(columns_.size()), 2});
  if (!data_.empty()) std::memcpy(t.i32(), data_.data(), data_.size() * sizeof(double));
  out.tensors["rows"] = std::move(t);
  return Status();
}

Status EpisodeLogResource::load_state(const StateDict& in) {
  auto c = in.strings.find("columns");
  auto t = in.tensors.find("rows");
  if (c == in.strings.end() || t == in.tensors.end())
    return Status::error("missing 'columns' or 'rows'");
  std::vector<std::string> cols;
  std::string cur;
  for (char ch : c->second) {
    if (ch == ',') {
      cols.push_back(cur);
      cur.clear();
    } else {
      cur += ch;
    }
  }
  if (!c->second.empty()) cols.push_back(cur);
  const Tensor& r = t->second;
  if (r.dtype() != DType::kI32 || r.rank() != 3 || r.dim(1) != static_cast<int64_t>(cols.size()) ||
      r.dim(2) != 2)
    return Status::error("tensor 'rows' does not match the columns");
  auto k = in.ints.find("key_columns");
  columns_ = cols;
  key_columns_ = k == in.ints.end() ? kKeyColumns : static_cast<int>(k->second);
  rows_ = r.dim(0);
  data_.assign(static_cast<size_t>(rows_) * cols.size(), 0.0);
  if (!data_.empty()) std::memcpy(data_.data(), r.i32(), data_.size() * sizeof(double));
  return Status();
}

std::vector<metrics::EpisodeMetrics> reporter_episodes(const EpisodeReporter& rep) {
  const auto& cols = rep.columns();
  std::vector<int> idx;
  for (metrics::Metric m : metrics::all_metrics()) {
    int found = -1;
    for (size_t i = 0; i < cols.size(); ++i)
      if (cols[i] == metrics::metric_name(m)) found = static_cast<int>(i);
    idx.push_back(found);
  }
  int steps = -1;
  for (size_t i = 0; i < cols.size(); ++i)
    if (cols[i] == "env_steps") steps = static_cast<int>(i);
  std::vector<metrics::EpisodeMetrics> out(static_cast<size_t>(rep.num_rows()));
  for (int64_t r = 0; r < rep.num_rows(); ++r) {
    const double* row = rep.row(r);
    metrics::EpisodeMetrics& e = out[static_cast<size_t>(r)];
    auto get = [&](size_t k) { return idx[k] < 0 ? 0.0 : row[idx[k]]; };
    e.raw_return = get(0);
    e.team_return = get(1);
    e.shaped_return = get(2);
    e.min_landmark_distance = get(3);
    e.mean_landmark_distance = get(4);
    e.landmarks_covered = get(5);
    e.landmarks_covered_tau = get(6);
    e.collision_rate = get(7);
    e.collisions = get(8);
    e.steps = steps < 0 ? 0 : static_cast<int64_t>(row[steps]);
  }
  return out;
}

std::string format_reporter_summary(const EpisodeReporter& rep, const std::string& title,
                                    int precision) {
  const auto& cols = rep.columns();
  const int64_t n = rep.num_rows();
  std::vector<bool> is_metric(cols.size(), false);
  bool all_metrics = true;
  for (metrics::Metric m : metrics::all_metrics()) {
    bool found = false;
    for (size_t i = 0; i < cols.size(); ++i)
      if (cols[i] == metrics::metric_name(m)) found = is_metric[i] = true;
    all_metrics = all_metrics && found;
  }
  std::string out;
  if (all_metrics && n > 0) {
    metrics::AlgorithmResult res;
    res.name = title;
    res.seeds.push_back(reporter_episodes(rep));
    metrics::TableOptions opt;
    opt.precision = precision;
    out = metrics::format_metric_matrix({res}, opt);
  } else {
    std::fill(is_metric.begin(), is_metric.end(), false);
    out = "| metric | " + title + " (n = " + std::to_string(n) + ") |\n|---|---|\n";
  }
  std::vector<double> v(static_cast<size_t>(n));
  for (size_t c = static_cast<size_t>(rep.num_key_columns()); c < cols.size(); ++c) {
    if (is_metric[c]) continue;
    for (int64_t r = 0; r < n; ++r) v[static_cast<size_t>(r)] = rep.row(r)[c];
    const metrics::Summary s = metrics::summarize(v);
    out += "| " + cols[c] + " | " + number(s.mean, precision) + " ± " + number(s.std, precision) +
           " |\n";
  }
  return out;
}

std::string format_runtime_reports(const Runtime& runtime, int precision) {
  std::string out;
  for (const auto& rs : runtime.pipeline().resources) {
    const auto* rep = interface_cast<EpisodeReporter>(runtime.resource(rs.name));
    if (rep == nullptr || rep->num_rows() == 0) continue;
    out += "\nepisodes of '" + rs.name + "' (" + rs.type + "): mean ± std over " +
           std::to_string(rep->num_rows()) + " episodes\n";
    out += format_reporter_summary(*rep, rs.name, precision);
  }
  return out;
}

Status register_metrics_operators(Registry& reg) {
  {
    ResourceContract rc;
    rc.type_key = "metrics.episode_log";
    rc.doc =
        "Finished single-env episodes, one row each (an EpisodeReporter: `marlflow run` "
        "prints its summary). Columns: episode, env, every metric of metrics.md, env_steps, "
        "curriculum values and extra columns.";
    rc.params = params_of(
        int_param("reserve_rows", 4096,
                  "rows preallocated (appending beyond them reallocates, at episode ends only)")
            .range(0, 1e9));
    MF_RETURN_IF_ERROR(reg.add_resource(rc, resource_factory_of<EpisodeLogResource>()));
  }
  MF_RETURN_IF_ERROR(reg.add_operator<AccumulateOp>());
  return Status();
}

}  // namespace mf
