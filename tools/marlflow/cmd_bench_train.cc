// marlflow bench train PIPELINE: training throughput and time to a target evaluation return, one
// forked child process per thread count (so peak RSS is per run); each child trains, evaluates
// every K schedule episodes with the evaluation protocol (tools/train/evaluator.h) and reports one
// JSON object back through shared memory. Evaluation time is excluded from every training rate and
// time. --repeat R runs the thread list R times in interleaved rounds (1, 2, 1, 2, ...), so that a
// noisy machine disturbs every thread count alike, and summarises each thread count by its median
// and best rate.
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "graph/runtime.h"
#include "tools/marlflow/commands.h"
#include "tools/train/evaluator.h"
#include "tools/train/train_session.h"

namespace mf::cli {
namespace {

using ojson = nlohmann::ordered_json;

struct BenchTrainArgs {
  PipelineArgs pipeline;
  std::optional<double> target;
  int64_t check_every = 10;
  std::string threads_list = "1,2";
  int repeat = 1;
  std::optional<int64_t> episodes;
  int eval_episodes = 0;
  bool json = false;
};

ojson nullable(bool has, double v) {
  return has && std::isfinite(v) ? ojson(v) : ojson(nullptr);
}

// The child's whole run; returns its JSON report (or {"error": ...}).
ojson bench_child(const BenchTrainArgs& a, int threads) {
  PipelineArgs pa = a.pipeline;
  pa.threads = threads;
  if (a.episodes) pa.sets.push_back("schedule.episodes=" + std::to_string(*a.episodes));
  LoadResult r = load_pipeline(pa);
  if (!r.ok()) return {{"threads", threads}, {"error", "pipeline does not validate"}};
  const Pipeline& p = *r.pipeline;
  auto made = train::TrainSession::create(r.pipeline);
  if (!made.ok()) return {{"threads", threads}, {"error", made.status().message()}};
  train::TrainSession& session = *made.value();
  const Runtime& rt = session.runtime();
  train::EvalOptions eo;
  eo.episodes = a.eval_episodes;
  eo.threads = threads;
  eo.load_plugin = plugin_loader();
  auto ev = train::Evaluator::create(p, registry(), eo);
  if (!ev.ok()) return {{"threads", threads}, {"error", ev.status().message()}};

  double eval_s = 0, ttr = 0, final_mean = NAN, final_std = NAN;
  int64_t etr = 0, evaluations = 0, env_episodes_at_target = 0;
  bool reached = false;
  ojson curve = ojson::array();
  const int64_t total = p.schedule.episodes;
  for (int64_t ep = 0; ep < total; ++ep) {
    Status st = session.run_episode();  // timed inside: evaluation time is not counted
    if (!st.ok()) return {{"threads", threads}, {"error", st.message()}};
    const double train_s = session.train_seconds();
    const bool check = (a.check_every > 0 && (ep + 1) % a.check_every == 0) || ep + 1 == total;
    if (!check) continue;
    auto res = ev.value()->evaluate(rt);
    if (!res.ok()) return {{"threads", threads}, {"error", res.status().message()}};
    ++evaluations;
    eval_s += res.value().seconds;
    final_mean = res.value().metrics.at("raw_return").mean;
    final_std = res.value().metrics.at("raw_return").std;
    curve.push_back({{"episode", ep + 1}, {"train_s", train_s}, {"raw_return", final_mean}});
    if (a.target && !reached && final_mean >= *a.target) {
      reached = true;
      ttr = train_s;
      etr = ep + 1;
      env_episodes_at_target = session.counters().episodes;
    }
  }
  const train::Counters counters = session.counters();
  const double env_steps = static_cast<double>(counters.env_steps);
  const double train_s = session.train_seconds();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  ojson out;
  out["threads"] = threads;
  out["schedule_episodes"] = total;
  out["training_episodes"] = counters.episodes;
  out["env_steps"] = counters.env_steps;
  out["gradient_steps"] = counters.gradient_steps;
  out["train_s"] = train_s;
  out["env_steps_per_s"] = nullable(train_s > 0, env_steps / train_s);
  out["time_to_return_s"] = nullable(reached, ttr);
  out["episodes_to_return"] = reached ? ojson(etr) : ojson(nullptr);
  out["training_episodes_to_return"] = reached ? ojson(env_episodes_at_target) : ojson(nullptr);
  out["peak_rss_mb"] = static_cast<double>(ru.ru_maxrss) / 1024.0;
  out["final_return"] = nullable(true, final_mean);
  out["final_return_std"] = nullable(true, final_std);
  out["eval_episodes"] = ev.value()->layout().episodes;
  out["evaluations"] = evaluations;
  out["eval_s"] = eval_s;
  out["curve"] = curve;
  return out;
}

// Children report through one shared anonymous mapping made before the first fork, and the
// parent does nothing between forks but wait: every child starts from the same parent memory
// image (heap layout included), so runs differ only in what they are asked to do.
constexpr size_t kReportBytes = size_t{8} << 20;  // per child: u64 length + JSON text

// Runs one child per entry of `threads` (a count may repeat), one after another; returns their
// reports in that order.
std::vector<ojson> run_children(const BenchTrainArgs& a, const std::vector<int>& threads) {
  const size_t n = threads.size();
  void* map =
      mmap(nullptr, n * kReportBytes, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  std::vector<ojson> out;
  if (map == MAP_FAILED) {
    for (int t : threads) out.push_back({{"threads", t}, {"error", "mmap failed"}});
    return out;
  }
  char* base = static_cast<char*>(map);
  std::vector<int> status(n, -1);
  std::cout.flush();
  std::cerr.flush();
  for (size_t i = 0; i < n; ++i) {
    pid_t pid = fork();
    if (pid < 0) break;
    if (pid == 0) {
      std::string line;
      try {
        line = bench_child(a, threads[i]).dump();
      } catch (const std::exception& e) {
        line = ojson{{"threads", threads[i]}, {"error", e.what()}}.dump();
      }
      if (line.size() + sizeof(uint64_t) > kReportBytes)
        line = ojson{{"threads", threads[i]}, {"error", "report too large"}}.dump();
      const uint64_t len = line.size();
      std::memcpy(base + i * kReportBytes + sizeof len, line.data(), line.size());
      std::memcpy(base + i * kReportBytes, &len, sizeof len);
      _exit(0);
    }
    waitpid(pid, &status[i], 0);
  }
  for (size_t i = 0; i < n; ++i) {
    uint64_t len = 0;
    std::memcpy(&len, base + i * kReportBytes, sizeof len);
    ojson r;
    try {
      if (len == 0 || len + sizeof len > kReportBytes) throw std::runtime_error("no report");
      r = ojson::parse(std::string(base + i * kReportBytes + sizeof len, len));
    } catch (const std::exception&) {
      r = {{"threads", threads[i]},
           {"error", "child exited without a report (status " + std::to_string(status[i]) + ")"}};
    }
    out.push_back(std::move(r));
  }
  munmap(map, n * kReportBytes);
  return out;
}

std::vector<int> parse_threads_list(const std::string& s) {
  std::vector<int> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      int t = std::stoi(item, &used);
      if (used != item.size() || t < 1 || t > 256) return {};
      out.push_back(t);
    } catch (const std::exception&) {
      return {};
    }
  }
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? NAN : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

void add_bench_train_command(CLI::App& app) {
  auto a = std::make_shared<BenchTrainArgs>();
  CLI::App* cmd = bench_command(app)->add_subcommand(
      "train",
      "training env-steps/s and time to a target evaluation return, one child per thread count");
  cmd->add_option("file", a->pipeline.file, "pipeline JSON file (with an evaluation section)")
      ->required();
  cmd->add_option("--seed", a->pipeline.seed, "override the pipeline seed");
  cmd->add_option("--set", a->pipeline.sets,
                  "override a value: dotted.path=value (JSON, else string); repeatable");
  cmd->add_option("--target", a->target,
                  "evaluation raw_return mean to reach (time_to_return_s is null if never)");
  cmd->add_option("--check-every", a->check_every,
                  "evaluate every K schedule episodes (and after the last); 0: only at the end")
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 40));
  cmd->add_option("--threads-list", a->threads_list, "comma-separated thread counts, e.g. 1,2");
  cmd->add_option("--episodes", a->episodes, "schedule episodes to train (default: the pipeline's)")
      ->check(CLI::Range(int64_t{1}, int64_t{1} << 40));
  cmd->add_option("--eval-episodes", a->eval_episodes,
                  "evaluation episodes (default: the pipeline's evaluation.episodes)")
      ->check(CLI::Range(0, 10000000));
  cmd->add_option("--repeat", a->repeat,
                  "run the thread list this many times in interleaved rounds; the summary gives "
                  "each thread count's median and best rate")
      ->check(CLI::Range(1, 50));
  cmd->add_flag("--json", a->json, "end with a JSON summary line");
  cmd->callback([a] {
    const std::vector<int> threads = parse_threads_list(a->threads_list);
    if (threads.empty()) {
      std::cerr << "error: --threads-list must be comma-separated ints in [1, 256]\n";
      throw Exit{1};
    }
    {
      LoadResult r = load_pipeline(a->pipeline);  // diagnostics before any child starts
      if (!r.ok()) throw Exit{1};
      if (!r.pipeline->evaluation.present) {
        std::cerr << "error: pipeline '" << r.pipeline->name
                  << "' has no \"evaluation\" section (docs/schema.md)\n";
        throw Exit{1};
      }
    }
    // Rounds of the whole list, one child after another: 1, 2, 1, 2, ... for --repeat 2.
    std::vector<int> order;
    for (int r = 0; r < a->repeat; ++r) order.insert(order.end(), threads.begin(), threads.end());
    ojson runs = ojson::array();
    bool failed = false;
    std::map<int, std::vector<double>> rates;  // thread count -> its rounds' rates, in order
    const std::vector<ojson> reports = run_children(*a, order);
    for (size_t i = 0; i < order.size(); ++i) {
      const int t = order[i];
      ojson run = reports[i];
      if (a->repeat > 1) run["round"] = static_cast<int>(i / threads.size()) + 1;
      if (run.contains("error")) {
        std::cerr << "error (threads " << t << "): " << run["error"].get<std::string>() << "\n";
        failed = true;
      } else {
        const double rate =
            run["env_steps_per_s"].is_number() ? run["env_steps_per_s"].get<double>() : NAN;
        if (std::isfinite(rate)) rates[t].push_back(rate);
        std::cout << "threads " << t << ": " << std::fixed << std::setprecision(0) << rate
                  << " env-steps/s over " << run["schedule_episodes"] << " schedule episodes ("
                  << std::setprecision(2) << run["train_s"].get<double>() << " s training, "
                  << run["eval_s"].get<double>() << " s evaluating), final eval raw_return "
                  << (run["final_return"].is_number() ? run["final_return"].get<double>() : NAN)
                  << ", time to return "
                  << (run["time_to_return_s"].is_null() ? std::string("never")
                                                        : run["time_to_return_s"].dump() + " s")
                  << ", peak RSS " << std::setprecision(1) << run["peak_rss_mb"].get<double>()
                  << " MB\n"
                  << std::defaultfloat;
      }
      runs.push_back(run);
    }
    // Per thread count: the median and the best (least disturbed) of its rounds. "scaling" is
    // the ratio of the medians (with one round, of the two runs); "scaling_best" of the bests.
    ojson by_threads = ojson::array();
    for (const auto& [t, v] : rates)  // in increasing thread count
      by_threads.push_back({{"threads", t},
                            {"rounds", v.size()},
                            {"median_env_steps_per_s", median(v)},
                            {"best_env_steps_per_s", *std::max_element(v.begin(), v.end())}});
    auto ratio = [&](bool best) -> double {
      if (rates.count(1) == 0 || rates.count(2) == 0) return NAN;
      const std::vector<double>&v1 = rates[1], &v2 = rates[2];
      return best
                 ? *std::max_element(v2.begin(), v2.end()) / *std::max_element(v1.begin(), v1.end())
                 : median(v2) / median(v1);
    };
    const double scaling = ratio(false), scaling_best = ratio(true);
    const bool scaled = std::isfinite(scaling);
    if (scaled) {
      std::cout << std::setprecision(3) << "scaling (2 threads / 1 thread";
      if (a->repeat > 1) std::cout << ", medians of " << a->repeat << " rounds";
      std::cout << "): " << scaling << "\n";
      if (a->repeat > 1) std::cout << "scaling of the best rounds: " << scaling_best << "\n";
    }
    if (a->json) {
      ojson j;
      j["bench"] = "train";
      j["pipeline"] = a->pipeline.file;
      j["target"] = a->target ? ojson(*a->target) : ojson(nullptr);
      j["check_every"] = a->check_every;
      j["eval_episodes"] = runs.empty() || !runs[0].contains("eval_episodes")
                               ? ojson(a->eval_episodes)
                               : runs[0]["eval_episodes"];
      j["repeat"] = a->repeat;
      j["runs"] = runs;
      j["by_threads"] = by_threads;
      j["scaling"] = scaled ? ojson(scaling) : ojson(nullptr);
      j["scaling_best"] = scaled ? ojson(scaling_best) : ojson(nullptr);
      std::cout << j.dump() << "\n";
    }
    if (failed) throw Exit{1};
  });
}

}  // namespace mf::cli
