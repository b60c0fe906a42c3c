// marlflow bench exchange (under mpirun -np R): the time of one exchange of data-parallel
// training (Collective::Channel::allgather over MPI, as the rollout gather and the update blocks
// use it) for messages from 8 B to 2 MiB per rank: the latency and bandwidth the scaling model
// of docs/performance.md takes.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <vector>

#include "tools/dist/dist.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_bench_exchange_command(CLI::App& app) {
  auto json = std::make_shared<bool>(false);
  CLI::App* cmd = bench_command(app)->add_subcommand(
      "exchange",
      "under mpirun -np R: microseconds per allgather of data-parallel training, 8 B to 2 MiB "
      "per rank");
  cmd->add_flag("--json", *json, "end with a JSON summary line");
  cmd->callback([json] {
    const dist::World& w = dist::world();
    auto c = dist::collective(std::chrono::seconds(60));
    if (!c.ok() || !c.value()) {
      std::cerr << "error: "
                << (c.ok() ? "bench exchange measures the ranks of an MPI job: run it as mpirun "
                             "-np R marlflow bench exchange (R >= 2, a build with MPI)"
                           : c.status().message())
                << "\n";
      throw Exit{1};
    }
    auto channel = c.value()->open_channel();
    nlohmann::ordered_json rows = nlohmann::ordered_json::array();
    if (w.rank == 0)
      std::printf("allgather over %d ranks (%s ... %s)\n%12s %10s %14s\n", w.size,
                  w.places.front().c_str(), w.places.back().c_str(), "bytes/rank", "us",
                  "MB/s received");
    for (size_t bytes = 8; bytes <= (size_t{2} << 20); bytes *= 8) {
      std::vector<char> in(bytes, static_cast<char>(w.rank)), out(bytes * w.size);
      // The same count on every rank: about 1 GiB received in all, at least 20 calls.
      const int64_t reps =
          std::max<int64_t>(20, static_cast<int64_t>((size_t{1} << 27) / (bytes * w.size)));
      for (int i = 0; i < 10; ++i) channel->allgather(in.data(), bytes, out.data());
      const auto t0 = std::chrono::steady_clock::now();
      for (int64_t i = 0; i < reps; ++i) channel->allgather(in.data(), bytes, out.data());
      const double us =
          std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() /
          static_cast<double>(reps);
      const double mbps = static_cast<double>(bytes * (w.size - 1)) / us;  // bytes/us = MB/s
      if (w.rank == 0) std::printf("%12zu %10.2f %14.1f\n", bytes, us, mbps);
      rows.push_back({{"bytes_per_rank", bytes}, {"reps", reps}, {"us", us}, {"mb_per_s", mbps}});
    }
    if (*json && w.rank == 0) {
      nlohmann::ordered_json j = {{"bench", "exchange"}, {"ranks", w.size}, {"sizes", rows}};
      std::cout << j.dump() << "\n";
    }
  });
}

}  // namespace mf::cli
