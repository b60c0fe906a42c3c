#include "tools/train/data_parallel.h"

#include <algorithm>
#include <cstring>
#include <nlohmann/json.hpp>

#include "graph/env_shape.h"
#include "graph/resource.h"

namespace mf::train {

namespace {

bool provides(const ResourceSpec& rs, std::string_view id) {
  if (!rs.entry) return false;
  const auto& p = rs.entry->contract.provides;
  return std::find(p.begin(), p.end(), id) != p.end();
}

// Replaces the entries under `prefix` + "." of `d` by `part`'s.
void replace_sub(StateDict& d, const std::string& prefix, StateDict part) {
  const std::string p = prefix + ".";
  auto drop = [&](auto& map) {
    for (auto it = map.begin(); it != map.end();)
      it = it->first.rfind(p, 0) == 0 ? map.erase(it) : std::next(it);
  };
  drop(d.tensors);
  drop(d.scalars);
  drop(d.ints);
  drop(d.strings);
  d.merge_prefixed(prefix, std::move(part));
}

}  // namespace

Result<std::vector<std::string>> rank_sets(const Pipeline& job, int rank, int ranks) {
  const auto& allowed = data_parallel_plugins();
  std::string names;
  for (const std::string& p : allowed) names += (names.empty() ? "" : ", ") + p;
  if (job.plugins.empty())
    return Status::error("pipeline '" + job.name + "' uses no plugin; data-parallel training " +
                         "(mpirun -np R marlflow train) runs the plugins " + names);
  for (const std::string& p : job.plugins)
    if (std::find(allowed.begin(), allowed.end(), p) == allowed.end())
      return Status::error("pipeline '" + job.name + "' uses plugin '" + p +
                           "', which data-parallel training (mpirun -np R marlflow train) does "
                           "not support yet: its resources do not exchange their updates "
                           "between ranks (supported: " +
                           names + ")");
  const ResourceSpec* env = nullptr;
  for (const ResourceSpec& rs : job.resources) {
    if (!provides(rs, EnvShape::kInterfaceId)) continue;
    if (env != nullptr)
      return Status::error("pipeline '" + job.name + "' has two envs ('" + env->name + "', '" +
                           rs.name + "'); data-parallel training splits one");
    env = &rs;
  }
  if (env == nullptr || !provides(*env, EnvRowsState::kInterfaceId) ||
      !env->params.contains("envs"))
    return Status::error("pipeline '" + job.name + "' has no env whose envs can be split over " +
                         "ranks");
  const int64_t envs = env->params.at("envs").get<int64_t>();
  if (envs % ranks != 0)
    return Status::error("resources." + env->name + ".params.envs (" + std::to_string(envs) +
                         ") must be a multiple of the " + std::to_string(ranks) +
                         " ranks: every rank steps an equal block of envs");
  const int64_t per = envs / ranks;
  const std::string at = "resources." + env->name + ".params.";
  return std::vector<std::string>{at + "envs=" + std::to_string(per),
                                  at + "first_env=" + std::to_string(per * rank),
                                  at + "job_envs=" + std::to_string(envs)};
}

RankExchange::RankExchange(std::shared_ptr<Collective> collective, const TrainSession& session)
    : collective_(std::move(collective)), channel_(collective_->open_channel()) {
  const Runtime& rt = session.runtime();
  for (const ResourceSpec& rs : rt.pipeline().resources) {
    const Resource* r = rt.resource(rs.name);
    if (interface_cast<EnvRowsState>(r) != nullptr) env_resources_.push_back(rs.name);
    if (const EnvShape* s = interface_cast<EnvShape>(r)) first_env_ = s->first_env;
  }
}

std::vector<std::string> RankExchange::allgather(const std::string& mine) {
  const auto n = static_cast<size_t>(ranks());
  int64_t size = static_cast<int64_t>(mine.size());
  std::vector<int64_t> sizes(n);
  channel_->allgather(&size, sizeof size, sizes.data());
  const auto widest = static_cast<size_t>(*std::max_element(sizes.begin(), sizes.end()));
  std::string padded = mine;
  padded.resize(widest);
  std::string all(widest * n, '\0');
  if (widest > 0) channel_->allgather(padded.data(), widest, all.data());
  std::vector<std::string> out;
  for (size_t r = 0; r < n; ++r)
    out.push_back(all.substr(r * widest, static_cast<size_t>(sizes[r])));
  return out;
}

bool RankExchange::merge_logs(const EpisodeReporter& local, bool stop, JobLog& job) {
  const size_t cols = local.columns().size();
  // [stop, then the rows], as doubles; column 1 (the env) in the job's indices.
  std::vector<double> mine{stop ? 1.0 : 0.0};
  for (int64_t i = 0; i < local.num_rows(); ++i) {
    const double* row = local.row(i);
    const size_t at = mine.size();
    mine.insert(mine.end(), row, row + cols);
    if (cols > 1) mine[at + 1] += static_cast<double>(first_env_);
  }
  const std::vector<std::string> all = allgather(
      std::string(reinterpret_cast<const char*>(mine.data()), mine.size() * sizeof(double)));
  job.columns_ = local.columns();
  job.keys_ = local.num_key_columns();
  job.rows_.clear();
  bool any_stop = false;
  for (const std::string& bytes : all) {
    std::vector<double> v(bytes.size() / sizeof(double));
    std::memcpy(v.data(), bytes.data(), v.size() * sizeof(double));
    any_stop = any_stop || v.at(0) != 0.0;
    for (size_t at = 1; at + cols <= v.size(); at += cols)
      job.rows_.emplace_back(v.begin() + static_cast<std::ptrdiff_t>(at),
                             v.begin() + static_cast<std::ptrdiff_t>(at + cols));
  }
  // Each rank's rows are in (episode, env) order already; the ranks' blocks interleave by
  // episode when an episode spans several.
  if (cols > 1)
    std::stable_sort(job.rows_.begin(), job.rows_.end(), [](const auto& a, const auto& b) {
      return a[0] != b[0] ? a[0] < b[0] : a[1] < b[1];
    });
  return any_stop;
}

Result<StateDict> RankExchange::job_state(const TrainSession& session, const StateDict* extra) {
  StateDict d;
  MF_RETURN_IF_ERROR(session.save_state(d, extra));
  for (const std::string& name : env_resources_) {
    const std::string prefix = "resources." + name;
    const std::vector<std::string> all = allgather(d.sub(prefix).to_json().dump());
    std::vector<StateDict> parts;
    for (size_t r = 0; r < all.size(); ++r) {
      auto part = StateDict::from_json(nlohmann::json::parse(all[r]));
      if (!part.ok())
        return part.status().with_prefix("rank " + std::to_string(r) + "'s " + prefix);
      parts.push_back(std::move(part).value());
    }
    const auto* rows = interface_cast<EnvRowsState>(session.runtime().resource(name));
    auto merged = rows->merge_ranks(parts);
    if (!merged.ok()) return merged.status().with_prefix(prefix);
    replace_sub(d, prefix, std::move(merged).value());
  }
  return d;
}

Result<StateDict> RankExchange::rank_state(const TrainSession& session,
                                           const StateDict& job) const {
  StateDict d = job;
  for (const std::string& name : env_resources_) {
    const std::string prefix = "resources." + name;
    const auto* rows = interface_cast<EnvRowsState>(session.runtime().resource(name));
    auto part = rows->rank_part(job.sub(prefix));
    if (!part.ok()) return part.status().with_prefix(prefix);
    replace_sub(d, prefix, std::move(part).value());
  }
  return d;
}

Counters RankExchange::job_counters(const Counters& mine) {
  const int64_t v[3] = {mine.env_steps, mine.agent_steps, mine.episodes};
  std::vector<int64_t> all(3 * static_cast<size_t>(ranks()));
  channel_->allgather(v, sizeof v, all.data());
  Counters job = mine;
  job.env_steps = job.agent_steps = job.episodes = 0;
  for (size_t r = 0; r < all.size(); r += 3) {
    job.env_steps += all[r];
    job.agent_steps += all[r + 1];
    job.episodes += all[r + 2];
  }
  return job;
}

}  // namespace mf::train
