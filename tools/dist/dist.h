// The ranks of an MPI job (`mpirun -np R marlflow ...`), for spreading work over processes and
// machines. MPI is an optional part of the build (MF_MPI): a build without it, or a process that
// mpirun did not start, is rank 0 of 1 and never calls MPI, so a single-machine run needs no
// MPI at all.
//
// What ranks exchange here is coordination, not data: small text messages, sent without
// blocking and received by polling, so that a waiting rank keeps checking that its peers are
// alive (Watch) instead of blocking in a collective that a dead or hung peer never joins.
#pragma once

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"
#include "graph/collective.h"

namespace mf::dist {

struct World {
  int rank = 0;
  int size = 1;
  int local_rank = 0;  // among the ranks on this rank's host
  int local_size = 1;
  std::vector<std::string> places;  // per rank: "host, pid N", for messages that name a rank
};

// First thing in main. Starts MPI (one thread calls it) when mpirun launched this process; an
// error when it did but this build has no MPI, since R copies of a serial command would each do
// the whole job into the same folders.
Status init(int* argc, char*** argv);
// The launcher variable that says this process is a rank of an MPI job ("" if none).
std::string launcher_variable();
const World& world();
// Whether this binary was built with MPI.
bool built_with_mpi();

// The end of the command, on every rank: waits for this rank's messages to be sent, then
// MPI_Finalize. With `code` != 0 while peers may still be working (release_peers not called),
// ends the whole job instead (MPI_Abort), so that no rank waits forever on one that gave up.
void finish(int code);
// Said once every peer has been told the job is over: from then on an error exit of this rank
// need not end the others.
void release_peers();
// Ends every rank of the job now (after `message` on stderr), or exits when not under MPI.
[[noreturn]] void abort_job(const std::string& message, int code);

struct Message {
  int from = 0;
  int tag = 0;
  std::string text;
};
// Sends `text` to rank `to` without blocking (the text is kept until MPI is done with it).
void send(int to, int tag, std::string text);
// The next message that has arrived from any rank, or nothing. Messages from one rank arrive in
// the order it sent them.
std::optional<Message> receive();

// The ranks of this job as a Collective, for data-parallel training (null without MPI, or with
// one rank). Its channels are duplicates of the world communicator; an allgather that has not
// completed after `timeout` (a rank died, hung or lost its connection) ends the job, naming the
// rank that waited. Needs MPI_THREAD_MULTIPLE (init asks for it): the actor's and the critic's
// channels are used at once from the executor's threads; an error when MPI does not give it.
Result<std::shared_ptr<Collective>> collective(std::chrono::milliseconds timeout);

// The environment for a child process of this rank, without the launcher's variables (OMPI_*,
// PMIX_*), so that the child runs as a plain process and never as a rank of this job.
std::vector<std::string> child_environment();

// The liveness of the peers a rank waits on. poll() sends this rank's heartbeat to each peer
// when one is due, receives what has arrived and returns all but the heartbeats; a peer that has
// sent nothing for `timeout` ends the job (abort_job), naming the rank, its host and pid.
class Watch {
 public:
  static constexpr int kHeartbeatTag = 1;
  Watch(std::vector<int> peers, std::chrono::milliseconds timeout,
        std::chrono::milliseconds period = std::chrono::milliseconds(1000));
  std::vector<Message> poll();
  // A peer that is done: no more heartbeats to it, and its silence is not a fault.
  void forget(int peer);
  bool watching(int peer) const;

 private:
  using Clock = std::chrono::steady_clock;
  struct Peer {
    int rank;
    Clock::time_point last_heard;
    Clock::time_point last_sent;
  };
  std::vector<Peer> peers_;
  std::chrono::milliseconds timeout_, period_;
};

}  // namespace mf::dist
