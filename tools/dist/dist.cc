#include "tools/dist/dist.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <list>
#include <thread>

#if MF_HAVE_MPI
#include <mpi.h>
#endif

extern char** environ;

namespace mf::dist {
namespace {

World g_world;

#if MF_HAVE_MPI
bool g_mpi = false;       // MPI_Init was called
int g_thread_level = 0;   // what MPI_Init_thread provided
bool g_released = false;  // release_peers: every peer knows the job is over

struct Pending {
  MPI_Request request = MPI_REQUEST_NULL;
  std::string text;  // sent from here: a list keeps its address while MPI reads it
};
std::list<Pending> g_pending;

void reap_sends() {
  for (auto it = g_pending.begin(); it != g_pending.end();) {
    int done = 0;
    MPI_Test(&it->request, &done, MPI_STATUS_IGNORE);
    it = done ? g_pending.erase(it) : std::next(it);
  }
}
#endif

bool is_launcher_name(const char* entry) {
  for (const char* prefix : {"OMPI_", "PMIX_", "PMI_", "OPAL_"})
    if (std::strncmp(entry, prefix, std::strlen(prefix)) == 0) return true;
  return false;
}

std::string seconds_text(std::chrono::milliseconds d) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f", static_cast<double>(d.count()) / 1000.0);
  return text;
}

}  // namespace

std::string launcher_variable() {
  // OpenMPI's mpirun sets the first two; MPICH's Hydra (and Slurm's PMI) the last two.
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"})
    if (std::getenv(v) != nullptr) return v;
  return "";
}

bool built_with_mpi() {
  return MF_HAVE_MPI != 0;
}

Status init(int* argc, char*** argv) {
  const std::string var = launcher_variable();
  if (var.empty()) return Status();
#if !MF_HAVE_MPI
  (void)argc;
  (void)argv;
  return Status::error("this process was started by mpirun (" + var +
                       " is set), but this marlflow was built without MPI (MF_MPI=OFF, or no "
                       "libopenmpi-dev when it was configured): build it with MPI, or run it "
                       "without mpirun");
#else
  // MULTIPLE for data-parallel training (collective() refuses less); compare and sweep call MPI
  // from one thread and work with any level.
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_MULTIPLE, &provided);
  g_thread_level = provided;
  g_mpi = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &g_world.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &g_world.size);
  MPI_Comm local;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, g_world.rank, MPI_INFO_NULL, &local);
  MPI_Comm_rank(local, &g_world.local_rank);
  MPI_Comm_size(local, &g_world.local_size);
  MPI_Comm_free(&local);
  // Every rank's host and pid, once, so that a message about a silent rank can say where it is.
  constexpr int kPlace = 128;
  char host[64] = {};
  ::gethostname(host, sizeof host - 1);
  char mine[kPlace] = {};
  std::snprintf(mine, sizeof mine, "%s, pid %d", host, static_cast<int>(::getpid()));
  std::vector<char> all(static_cast<size_t>(kPlace) * static_cast<size_t>(g_world.size));
  MPI_Allgather(mine, kPlace, MPI_CHAR, all.data(), kPlace, MPI_CHAR, MPI_COMM_WORLD);
  for (int r = 0; r < g_world.size; ++r)
    g_world.places.emplace_back(all.data() + static_cast<size_t>(r) * kPlace);
  return Status();
#endif
}

const World& world() {
  if (g_world.places.empty()) {
    char host[64] = {};
    ::gethostname(host, sizeof host - 1);
    g_world.places.push_back(std::string(host) + ", pid " + std::to_string(::getpid()));
  }
  return g_world;
}

void release_peers() {
#if MF_HAVE_MPI
  g_released = true;
#endif
}

void finish(int code) {
#if MF_HAVE_MPI
  if (!g_mpi) return;
  if (code != 0 && !g_released && g_world.size > 1) MPI_Abort(MPI_COMM_WORLD, code);
  while (!g_pending.empty()) {
    MPI_Wait(&g_pending.front().request, MPI_STATUS_IGNORE);
    g_pending.pop_front();
  }
  MPI_Finalize();
  g_mpi = false;
#else
  (void)code;
#endif
}

void abort_job(const std::string& message, int code) {
  std::cerr << message << std::endl;
#if MF_HAVE_MPI
  if (g_mpi) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::exit(code);
}

void send(int to, int tag, std::string text) {
#if MF_HAVE_MPI
  if (!g_mpi) return;
  reap_sends();
  Pending& p = g_pending.emplace_back();
  p.text = std::move(text);
  MPI_Isend(p.text.data(), static_cast<int>(p.text.size()), MPI_CHAR, to, tag, MPI_COMM_WORLD,
            &p.request);
#else
  (void)to;
  (void)tag;
  (void)text;
#endif
}

std::optional<Message> receive() {
#if MF_HAVE_MPI
  if (!g_mpi) return std::nullopt;
  reap_sends();
  int arrived = 0;
  MPI_Status st;
  MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &arrived, &st);
  if (!arrived) return std::nullopt;
  int count = 0;
  MPI_Get_count(&st, MPI_CHAR, &count);
  Message m;
  m.from = st.MPI_SOURCE;
  m.tag = st.MPI_TAG;
  m.text.assign(static_cast<size_t>(count), '\0');
  // The earliest message from that rank with that tag: the one probed (one thread receives).
  MPI_Recv(m.text.data(), count, MPI_CHAR, m.from, m.tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  return m;
#else
  return std::nullopt;
#endif
}

#if MF_HAVE_MPI
namespace {

class MpiChannel : public Collective::Channel {
 public:
  MpiChannel(MPI_Comm comm, int index, std::chrono::milliseconds timeout)
      : comm_(comm), index_(index), timeout_(timeout) {}
  ~MpiChannel() override {
    if (g_mpi) MPI_Comm_free(&comm_);
  }
  void allgather(const void* in, size_t bytes, void* out) override {
    if (bytes > static_cast<size_t>(INT32_MAX))
      abort_job("error: a data-parallel exchange of " + std::to_string(bytes) +
                    " bytes is above MPI's 2^31 - 1 per rank",
                1);
    MPI_Request request = MPI_REQUEST_NULL;
    const int n = static_cast<int>(bytes);
    MPI_Iallgather(in, n, MPI_BYTE, out, n, MPI_BYTE, comm_, &request);
    // Poll, so that a peer that never joins ends the job instead of hanging it; spin for the
    // first millisecond (an exchange between live ranks is that fast), then sleep between polls.
    const auto start = std::chrono::steady_clock::now();
    for (int done = 0;;) {
      MPI_Test(&request, &done, MPI_STATUS_IGNORE);
      if (done) return;
      const auto waited = std::chrono::steady_clock::now() - start;
      if (waited > timeout_) {
        const World& w = world();
        abort_job("error: rank " + std::to_string(w.rank) + " of " + std::to_string(w.size) + " (" +
                      w.places[static_cast<size_t>(w.rank)] + ") waited " +
                      seconds_text(std::chrono::duration_cast<std::chrono::milliseconds>(waited)) +
                      " s for the other ranks in exchange " + std::to_string(index_) +
                      " of the data-parallel training (the limit is " + seconds_text(timeout_) +
                      " s, --rank-timeout): a rank has stopped, hung or lost its connection",
                  1);
      }
      if (waited > std::chrono::milliseconds(1))
        std::this_thread::sleep_for(std::chrono::microseconds(50));
    }
  }

 private:
  MPI_Comm comm_;
  int index_;
  std::chrono::milliseconds timeout_;
};

class MpiCollective : public Collective {
 public:
  explicit MpiCollective(std::chrono::milliseconds timeout) : timeout_(timeout) {}
  int rank() const override { return world().rank; }
  int size() const override { return world().size; }
  std::unique_ptr<Channel> open_channel() override {
    MPI_Comm comm;
    MPI_Comm_dup(MPI_COMM_WORLD, &comm);
    return std::make_unique<MpiChannel>(comm, opened_++, timeout_);
  }

 private:
  std::chrono::milliseconds timeout_;
  int opened_ = 0;
};

}  // namespace
#endif

Result<std::shared_ptr<Collective>> collective(std::chrono::milliseconds timeout) {
#if MF_HAVE_MPI
  if (!g_mpi || g_world.size == 1) return std::shared_ptr<Collective>();
  if (g_thread_level < MPI_THREAD_MULTIPLE)
    return Status::error(
        "this MPI library gives no MPI_THREAD_MULTIPLE, which data-parallel training needs "
        "(the actor's and the critic's updates exchange their blocks at the same time)");
  return std::shared_ptr<Collective>(std::make_shared<MpiCollective>(timeout));
#else
  (void)timeout;
  return std::shared_ptr<Collective>();
#endif
}

std::vector<std::string> child_environment() {
  std::vector<std::string> env;
  for (char** e = environ; *e != nullptr; ++e)
    if (!is_launcher_name(*e)) env.emplace_back(*e);
  return env;
}

Watch::Watch(std::vector<int> peers, std::chrono::milliseconds timeout,
             std::chrono::milliseconds period)
    : timeout_(timeout), period_(period) {
  const auto now = Clock::now();
  for (int r : peers) peers_.push_back(Peer{r, now, now - period});
}

std::vector<Message> Watch::poll() {
  const auto now = Clock::now();
  for (Peer& p : peers_) {
    if (now - p.last_sent < period_) continue;
    send(p.rank, kHeartbeatTag, "");
    p.last_sent = now;
  }
  std::vector<Message> out;
  while (std::optional<Message> m = receive()) {
    for (Peer& p : peers_)
      if (p.rank == m->from) p.last_heard = Clock::now();
    if (m->tag != kHeartbeatTag) out.push_back(std::move(*m));
  }
  for (const Peer& p : peers_) {
    const auto silent = std::chrono::duration_cast<std::chrono::milliseconds>(now - p.last_heard);
    if (silent <= timeout_) continue;
    const World& w = world();
    abort_job("error: rank " + std::to_string(p.rank) + " of " + std::to_string(w.size) + " (" +
                  (p.rank < static_cast<int>(w.places.size()) ? w.places[p.rank] : "?") +
                  ") has sent nothing for " + seconds_text(silent) + " s (the limit is " +
                  seconds_text(timeout_) +
                  " s, --rank-timeout): it has stopped, hung or lost its connection; rank " +
                  std::to_string(w.rank) + " ends the job",
              1);
  }
  return out;
}

void Watch::forget(int peer) {
  std::erase_if(peers_, [peer](const Peer& p) { return p.rank == peer; });
}

bool Watch::watching(int peer) const {
  for (const Peer& p : peers_)
    if (p.rank == peer) return true;
  return false;
}

}  // namespace mf::dist
