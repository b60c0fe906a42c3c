// Golden trajectories of simple_spread_v3 (shared/golden/simple_spread_v3/, format
// "simple_spread_v3-golden/1"): loader with precise error messages, replay through SimpleSpread
// (one env per case, or many cases batched into one vectorised SimpleSpread), and reports.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

namespace mf::env {

inline constexpr const char* kGoldenFormat = "simple_spread_v3-golden/1";

struct GoldenStep {
  int t = 0;
  std::vector<int32_t> actions;           // [N] (discrete cases)
  std::vector<float> continuous_actions;  // [N*5] (continuous cases)
  std::vector<double> obs;                // [N*6N] float32 values stored as double
  std::vector<double> obs_f64;            // [N*6N]
  std::vector<double> rewards;            // [N]
  std::vector<double> local_reward;       // [N]
  double global_reward = 0.0;
  int colliding_pairs = 0;
  std::vector<double> agent_pos;                   // [N*2]
  std::vector<double> agent_vel;                   // [N*2]
  std::vector<uint8_t> terminations, truncations;  // [N]
};

struct GoldenCase {
  std::string path;  // file it came from (for messages)
  std::string case_id;
  int agents = 0;
  int max_cycles = 0;
  double local_ratio = 0.0;
  bool continuous = false;
  uint64_t reset_seed = 0;
  std::vector<double> agent_pos, agent_vel, landmark_pos;  // initial state, [N*2] each
  std::vector<double> initial_obs, initial_obs_f64;        // [N*6N]
  std::vector<GoldenStep> steps;
};

// "" on success, else "<file>: <JSON pointer>: <problem>".
std::string load_golden(const std::string& path, GoldenCase* out);
std::string parse_golden(const std::string& text, const std::string& name, GoldenCase* out);

struct ReplayTolerance {
  double abs = 1e-9;           // double fields
  double obs_ulp = 0x1.0p-23;  // float obs: |a - b| <= obs_ulp * max(1, |b|)
};

// Largest deviation per field over the initial observation and every step.
struct ReplayDeviation {
  double agent_pos = 0.0, agent_vel = 0.0, rewards = 0.0, global_reward = 0.0, local_reward = 0.0,
         obs_f64 = 0.0;
  double obs_abs = 0.0;   // max |a - b| of float32 observations
  double obs_ulps = 0.0;  // max |a - b| / (2^-23 * max(1, |b|)); <= 1 passes
  int64_t colliding_pairs_mismatches = 0;
  int64_t truncation_mismatches = 0;
  int64_t termination_mismatches = 0;
};

struct ReplayResult {
  std::string path, case_id;
  int agents = 0;
  int steps = 0;
  bool continuous = false;
  int batch_size = 1;  // cases stepped together in one SimpleSpread
  ReplayDeviation dev;
  bool refused_after_end = false;  // check_can_step refused a step after the last record
  bool pass = false;
  std::string failure;  // first failure: field and step, "" when pass
};

ReplayResult replay(const GoldenCase& c, const ReplayTolerance& tol = {});
// Cases with equal (N, max_cycles, continuous) run as one SimpleSpread with E = group size;
// the env's local_ratio is the first case's and other cases' rewards are mixed from the
// stored global and local terms with their own local_ratio. Results in input order.
std::vector<ReplayResult> replay_batch(const std::vector<const GoldenCase*>& cases,
                                       const ReplayTolerance& tol = {});

std::string golden_report_json(const std::vector<ReplayResult>& results);
std::string golden_report_text(const std::vector<ReplayResult>& results);

// `marlflow env check CASE.json... [--json] [--batch]`: loads, replays, prints; returns the exit
// code (0 all pass, 1 a case failed or a file could not be loaded, as docs/cli.md says).
int run_env_check(const std::vector<std::string>& paths, bool json, bool batch, std::ostream& out,
                  std::ostream& err);

}  // namespace mf::env
