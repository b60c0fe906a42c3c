// Data-parallel training (`mpirun -np R marlflow train`): every rank runs a TrainSession of its
// block of the job's envs (the env's envs, first_env and job_envs set by rank_sets); the PPO
// networks exchange their update blocks and the rollout is gathered (RuntimeOptions::
// collective), so every rank holds the same weights. What the train command adds on top is
// here: the job's episode log on every rank, checkpoints of the job's state whatever the rank
// count, and the job's counters.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "base/state_dict.h"
#include "base/status.h"
#include "graph/collective.h"
#include "graph/pipeline.h"
#include "graph/report.h"
#include "tools/train/train_session.h"

namespace mf::train {

// The plugins whose resources take part in data-parallel training (their networks exchange
// update blocks, their rollout is gathered); a pipeline with any other is refused.
inline const std::vector<std::string>& data_parallel_plugins() {
  static const std::vector<std::string> p = {"mappo", "ippo"};
  return p;
}

// The "path=value" sets that make `job` (the pipeline of the whole job) the pipeline of rank
// `rank` of `ranks`: its env's envs split into equal blocks in rank order. An error when the
// pipeline has no single env, its envs are not a multiple of the ranks, or it uses a plugin
// data-parallel training does not support.
Result<std::vector<std::string>> rank_sets(const Pipeline& job, int rank, int ranks);

// An episode log of rows held here (the job's rows of one episode, merged from every rank).
class JobLog : public EpisodeReporter {
 public:
  const std::vector<std::string>& columns() const override { return columns_; }
  int num_key_columns() const override { return keys_; }
  int64_t num_rows() const override { return static_cast<int64_t>(rows_.size()); }
  const double* row(int64_t i) const override { return rows_[static_cast<size_t>(i)].data(); }
  void clear() override { rows_.clear(); }

 private:
  friend class RankExchange;
  std::vector<std::string> columns_;
  int keys_ = 0;
  std::vector<std::vector<double>> rows_;
};

// The training command's exchanges between the ranks, on a channel of its own. Every rank
// calls every method at the same point of the run.
class RankExchange {
 public:
  // Opens its channel: after the session (whose resources open theirs first).
  RankExchange(std::shared_ptr<Collective> collective, const TrainSession& session);
  int rank() const { return collective_->rank(); }
  int ranks() const { return collective_->size(); }

  // Every rank's `mine`, in rank order.
  std::vector<std::string> allgather(const std::string& mine);
  // The episode's rows of every rank's `local` log into `job`, in (episode, env) order with the
  // job's env indices; returns whether any rank passed `stop` (a signal arrived there).
  bool merge_logs(const EpisodeReporter& local, bool stop, JobLog& job);
  // The session's whole state (TrainSession::save_state) with the env rows of every rank: the
  // job's state, as one process of all the envs would save it.
  Result<StateDict> job_state(const TrainSession& session, const StateDict* extra);
  // This rank's part of a job's state (of a run with any number of ranks), for load_state.
  Result<StateDict> rank_state(const TrainSession& session, const StateDict& job) const;
  // The job's counters: env and agent steps and episodes added over the ranks.
  Counters job_counters(const Counters& mine);

 private:
  std::shared_ptr<Collective> collective_;
  std::unique_ptr<Collective::Channel> channel_;
  int first_env_ = 0;
  std::vector<std::string> env_resources_;  // names of the EnvRowsState resources
};

}  // namespace mf::train
