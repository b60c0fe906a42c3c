// The ranks of a data-parallel job as threads of one process, for tests: thread_ranks(R) gives
// R Collectives that share their channels (channel c of every rank is one rendezvous).
// allgather blocks until all R ranks have called it on that channel; the last to arrive copies
// every rank's bytes to every rank.
#pragma once

#include <memory>
#include <vector>

#include "graph/collective.h"

namespace mf::testing {

std::vector<std::shared_ptr<Collective>> thread_ranks(int ranks);

}  // namespace mf::testing
