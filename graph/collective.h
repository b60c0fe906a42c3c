// Collective: the processes (ranks) of a data-parallel job, as the resources that combine their
// work see them. A resource reaches it through ResourceContext::collective (null in a single
// process, the usual case) and opens its own Channel; the job's launcher (MPI in tools/dist, or
// threads in tests) implements it.
#pragma once

#include <cstddef>
#include <memory>
#include <string_view>
#include <vector>

#include "base/state_dict.h"
#include "base/status.h"

namespace mf {

class Collective {
 public:
  // An independent stream of collective calls: calls on different channels may run at the same
  // time on different threads (the actor's and the critic's updates do), calls on one channel
  // run one at a time, in the same order on every rank.
  class Channel {
   public:
    virtual ~Channel() = default;
    // Every rank gives `bytes` bytes (the same count on every rank) and receives every rank's,
    // in rank order, in out[size() * bytes]. Returns once every rank has joined; a rank that
    // does not join within the launcher's timeout ends the job, with a message naming it.
    virtual void allgather(const void* in, size_t bytes, void* out) = 0;
  };

  virtual ~Collective() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // A new channel. Every rank opens its channels in the same order (resources open theirs in
  // open(), which the runtime calls in one fixed order on every rank).
  virtual std::unique_ptr<Channel> open_channel() = 0;
};

// A resource whose state holds one row per env (the env itself), so that a data-parallel job's
// checkpoint holds the job's envs in one state, loadable with any number of ranks: every rank
// saves the rows of its own envs, merge_ranks joins them (in rank order) into the job's state,
// and rank_part cuts this process's envs out of a job's state. Provided under kInterfaceId.
class EnvRowsState {
 public:
  static constexpr std::string_view kInterfaceId = "mf.env_rows_state";
  virtual ~EnvRowsState() = default;
  virtual Result<StateDict> merge_ranks(const std::vector<StateDict>& ranks) const = 0;
  virtual Result<StateDict> rank_part(const StateDict& job) const = 0;
};

}  // namespace mf
