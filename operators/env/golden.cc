#include "operators/env/golden.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <tuple>

#include "base/json_read.h"
#include "operators/env/simple_spread.h"

namespace mf::env {
namespace {

using nlohmann::json;

// Parsing helpers: each returns false after writing "<file>: <pointer>: <problem>" to *err.
struct Parser {
  std::string name;
  std::string err;

  bool fail(const std::string& ptr, const std::string& what) {
    err = name + ": " + (ptr.empty() ? std::string("/") : ptr) + ": " + what;
    return false;
  }
  const json* field(const json& obj, const std::string& ptr, const char* key) {
    if (!obj.is_object()) {
      fail(ptr, "expected an object");
      return nullptr;
    }
    auto it = obj.find(key);
    if (it == obj.end()) {
      fail(ptr + "/" + key, "missing field");
      return nullptr;
    }
    return &*it;
  }
  bool number(const json& v, const std::string& ptr, double* out) {
    if (!v.is_number()) return fail(ptr, "expected a number, got " + std::string(v.type_name()));
    *out = v.get<double>();
    return true;
  }
  bool integer(const json& v, const std::string& ptr, int64_t* out) {
    if (!v.is_number_integer())
      return fail(ptr, "expected an integer, got " + std::string(v.type_name()));
    *out = v.get<int64_t>();
    return true;
  }
  bool boolean(const json& v, const std::string& ptr, bool* out) {
    if (!v.is_boolean()) return fail(ptr, "expected true/false, got " + std::string(v.type_name()));
    *out = v.get<bool>();
    return true;
  }
  bool array(const json& v, const std::string& ptr, size_t len) {
    if (!v.is_array()) return fail(ptr, "expected an array, got " + std::string(v.type_name()));
    if (v.size() != len) {
      return fail(ptr, "expected an array of length " + std::to_string(len) + ", got length " +
                           std::to_string(v.size()));
    }
    return true;
  }
  // Array of len numbers appended to out.
  bool numbers(const json& v, const std::string& ptr, size_t len, std::vector<double>* out) {
    if (!array(v, ptr, len)) return false;
    for (size_t i = 0; i < len; ++i) {
      double x = 0.0;
      if (!number(v[i], ptr + "/" + std::to_string(i), &x)) return false;
      out->push_back(x);
    }
    return true;
  }
  // rows x cols matrix (list of lists) appended row-major.
  bool matrix(const json& v, const std::string& ptr, size_t rows, size_t cols,
              std::vector<double>* out) {
    if (!array(v, ptr, rows)) return false;
    for (size_t r = 0; r < rows; ++r)
      if (!numbers(v[r], ptr + "/" + std::to_string(r), cols, out)) return false;
    return true;
  }
  bool flags(const json& v, const std::string& ptr, size_t len, std::vector<uint8_t>* out) {
    if (!array(v, ptr, len)) return false;
    for (size_t i = 0; i < len; ++i) {
      bool b = false;
      if (!boolean(v[i], ptr + "/" + std::to_string(i), &b)) return false;
      out->push_back(b ? 1 : 0);
    }
    return true;
  }
};

bool parse_case(const json& root, Parser& p, GoldenCase* c) {
  const json* f = p.field(root, "", "format");
  if (!f) return false;
  if (!f->is_string() || f->get<std::string>() != kGoldenFormat)
    return p.fail("/format", "expected \"" + std::string(kGoldenFormat) + "\", got " + f->dump());
  if (const json* id = p.field(root, "", "case_id")) {
    if (!id->is_string()) return p.fail("/case_id", "expected a string");
    c->case_id = id->get<std::string>();
  } else {
    return false;
  }
  const json* cfg = p.field(root, "", "config");
  if (!cfg) return false;
  int64_t n = 0, mc = 0;
  const json* v;
  if (!(v = p.field(*cfg, "/config", "N")) || !p.integer(*v, "/config/N", &n)) return false;
  if (n < 1) return p.fail("/config/N", "must be >= 1");
  if (!(v = p.field(*cfg, "/config", "max_cycles")) || !p.integer(*v, "/config/max_cycles", &mc))
    return false;
  if (mc < 1) return p.fail("/config/max_cycles", "must be >= 1");
  if (!(v = p.field(*cfg, "/config", "local_ratio")) ||
      !p.number(*v, "/config/local_ratio", &c->local_ratio))
    return false;
  if (!SimpleSpread::check_local_ratio(c->local_ratio).empty())
    return p.fail("/config/local_ratio", "must satisfy 0 <= local_ratio <= 1");
  if (!(v = p.field(*cfg, "/config", "continuous_actions")) ||
      !p.boolean(*v, "/config/continuous_actions", &c->continuous))
    return false;
  c->agents = static_cast<int>(n);
  c->max_cycles = static_cast<int>(mc);
  const size_t N = static_cast<size_t>(n), od = 6 * N;

  if (const json* rs = root.find("reset_seed") != root.end() ? &root["reset_seed"] : nullptr) {
    int64_t s = 0;
    if (!p.integer(*rs, "/reset_seed", &s)) return false;
    c->reset_seed = static_cast<uint64_t>(s);
  }
  if ((v = root.find("obs_dim") != root.end() ? &root["obs_dim"] : nullptr)) {
    int64_t d = 0;
    if (!p.integer(*v, "/obs_dim", &d)) return false;
    if (d != static_cast<int64_t>(od))
      return p.fail("/obs_dim",
                    "is " + std::to_string(d) + ", expected 6N = " + std::to_string(od));
  }

  const json* init = p.field(root, "", "initial_state");
  if (!init) return false;
  const json* agents = p.field(*init, "/initial_state", "agents");
  if (!agents || !p.array(*agents, "/initial_state/agents", N)) return false;
  for (size_t i = 0; i < N; ++i) {
    const std::string ptr = "/initial_state/agents/" + std::to_string(i);
    const json* pos = p.field((*agents)[i], ptr, "pos");
    if (!pos || !p.numbers(*pos, ptr + "/pos", 2, &c->agent_pos)) return false;
    const json* vel = p.field((*agents)[i], ptr, "vel");
    if (!vel || !p.numbers(*vel, ptr + "/vel", 2, &c->agent_vel)) return false;
  }
  const json* lms = p.field(*init, "/initial_state", "landmarks");
  if (!lms || !p.array(*lms, "/initial_state/landmarks", N)) return false;
  for (size_t k = 0; k < N; ++k) {
    const std::string ptr = "/initial_state/landmarks/" + std::to_string(k);
    const json* pos = p.field((*lms)[k], ptr, "pos");
    if (!pos || !p.numbers(*pos, ptr + "/pos", 2, &c->landmark_pos)) return false;
  }
  if (!(v = p.field(root, "", "initial_obs")) ||
      !p.matrix(*v, "/initial_obs", N, od, &c->initial_obs))
    return false;
  if (!(v = p.field(root, "", "initial_obs_f64")) ||
      !p.matrix(*v, "/initial_obs_f64", N, od, &c->initial_obs_f64))
    return false;

  const json* steps = p.field(root, "", "steps");
  if (!steps) return false;
  if (!p.array(*steps, "/steps", static_cast<size_t>(mc))) return false;
  if ((v = root.find("num_steps") != root.end() ? &root["num_steps"] : nullptr)) {
    int64_t ns = 0;
    if (!p.integer(*v, "/num_steps", &ns)) return false;
    if (ns != mc)
      return p.fail("/num_steps",
                    "is " + std::to_string(ns) + ", expected max_cycles = " + std::to_string(mc));
  }
  c->steps.resize(static_cast<size_t>(mc));
  for (size_t t = 0; t < static_cast<size_t>(mc); ++t) {
    const json& s = (*steps)[t];
    const std::string ptr = "/steps/" + std::to_string(t);
    GoldenStep& g = c->steps[t];
    int64_t tt = 0;
    if (!(v = p.field(s, ptr, "t")) || !p.integer(*v, ptr + "/t", &tt)) return false;
    if (tt != static_cast<int64_t>(t) + 1)
      return p.fail(ptr + "/t", "is " + std::to_string(tt) + ", expected " + std::to_string(t + 1));
    g.t = static_cast<int>(tt);
    const json* a = p.field(s, ptr, "actions");
    if (!a || !p.array(*a, ptr + "/actions", N)) return false;
    for (size_t i = 0; i < N; ++i) {
      const std::string ap = ptr + "/actions/" + std::to_string(i);
      if (c->continuous) {
        std::vector<double> tmp;
        if (!p.numbers((*a)[i], ap, kActions, &tmp)) return false;
        for (double x : tmp) g.continuous_actions.push_back(static_cast<float>(x));
      } else {
        int64_t x = 0;
        if (!p.integer((*a)[i], ap, &x)) return false;
        if (x < 0 || x >= kActions)
          return p.fail(ap, "discrete action " + std::to_string(x) + " outside 0..4");
        g.actions.push_back(static_cast<int32_t>(x));
      }
    }
    if (!(v = p.field(s, ptr, "obs")) || !p.matrix(*v, ptr + "/obs", N, od, &g.obs)) return false;
    if (!(v = p.field(s, ptr, "obs_f64")) || !p.matrix(*v, ptr + "/obs_f64", N, od, &g.obs_f64))
      return false;
    if (!(v = p.field(s, ptr, "rewards")) || !p.numbers(*v, ptr + "/rewards", N, &g.rewards))
      return false;
    if (!(v = p.field(s, ptr, "local_reward")) ||
        !p.numbers(*v, ptr + "/local_reward", N, &g.local_reward))
      return false;
    if (!(v = p.field(s, ptr, "global_reward")) ||
        !p.number(*v, ptr + "/global_reward", &g.global_reward))
      return false;
    int64_t cp = 0;
    if (!(v = p.field(s, ptr, "colliding_pairs")) || !p.integer(*v, ptr + "/colliding_pairs", &cp))
      return false;
    g.colliding_pairs = static_cast<int>(cp);
    if (!(v = p.field(s, ptr, "agent_pos")) ||
        !p.matrix(*v, ptr + "/agent_pos", N, 2, &g.agent_pos))
      return false;
    if (!(v = p.field(s, ptr, "agent_vel")) ||
        !p.matrix(*v, ptr + "/agent_vel", N, 2, &g.agent_vel))
      return false;
    if (!(v = p.field(s, ptr, "terminations")) ||
        !p.flags(*v, ptr + "/terminations", N, &g.terminations))
      return false;
    if (!(v = p.field(s, ptr, "truncations")) ||
        !p.flags(*v, ptr + "/truncations", N, &g.truncations))
      return false;
  }
  return true;
}

double max_abs_diff(const double* a, const std::vector<double>& b, size_t off, size_t len,
                    double cur) {
  for (size_t i = 0; i < len; ++i) {
    const double d = std::abs(a[i] - b[off + i]);
    cur = (d > cur || std::isnan(d)) ? d : cur;
  }
  return cur;
}

void note(ReplayResult& r, bool bad, const std::string& what) {
  if (bad && r.failure.empty()) r.failure = what;
}

// Replays cases that share (N, max_cycles, continuous) in one SimpleSpread with E = cases.size().
void replay_group(const std::vector<const GoldenCase*>& group, const ReplayTolerance& tol,
                  std::vector<ReplayResult*> results) {
  const GoldenCase& first = *group[0];
  const int n = first.agents, ne = static_cast<int>(group.size()), od = 6 * n;
  SpreadConfig cfg;
  cfg.agents = n;
  cfg.envs = ne;
  cfg.max_cycles = first.max_cycles;
  cfg.local_ratio = first.local_ratio;
  cfg.continuous = first.continuous;
  SimpleSpread env(cfg);
  env.reset(12345, 0);  // any seed: every row is overwritten below
  for (int e = 0; e < ne; ++e) {
    const GoldenCase& c = *group[e];
    env.set_state(e, c.agent_pos.data(), c.agent_vel.data(), c.landmark_pos.data());
    ReplayResult& r = *results[e];
    r.path = c.path;
    r.case_id = c.case_id;
    r.agents = n;
    r.steps = static_cast<int>(c.steps.size());
    r.continuous = c.continuous;
    r.batch_size = ne;
  }
  const size_t en = static_cast<size_t>(ne) * n;
  std::vector<float> obs(en * od);
  std::vector<double> obs64(en * od);
  std::vector<int32_t> act(en);
  std::vector<float> cact(en * kActions);

  auto compare_obs = [&](int step) {
    env.observe_rows(0, ne, obs.data());
    env.observe_f64_rows(0, ne, obs64.data());
    for (int e = 0; e < ne; ++e) {
      const GoldenCase& c = *group[e];
      ReplayResult& r = *results[e];
      const std::vector<double>& want = step == 0 ? c.initial_obs : c.steps[step - 1].obs;
      const std::vector<double>& want64 = step == 0 ? c.initial_obs_f64 : c.steps[step - 1].obs_f64;
      const size_t off = static_cast<size_t>(e) * n * od;
      for (size_t q = 0; q < static_cast<size_t>(n) * od; ++q) {
        const double d = std::abs(static_cast<double>(obs[off + q]) - want[q]);
        const double ulps = d / (tol.obs_ulp * std::max(1.0, std::abs(want[q])));
        r.dev.obs_abs = std::max(r.dev.obs_abs, d);
        r.dev.obs_ulps = (ulps > r.dev.obs_ulps || std::isnan(ulps)) ? ulps : r.dev.obs_ulps;
        note(r, !(ulps <= 1.0),
             "obs at step " + std::to_string(step) + " index " + std::to_string(q));
      }
      r.dev.obs_f64 =
          max_abs_diff(obs64.data() + off, want64, 0, static_cast<size_t>(n) * od, r.dev.obs_f64);
      note(r, !(r.dev.obs_f64 <= tol.abs), "obs_f64 at step " + std::to_string(step));
    }
  };

  compare_obs(0);
  const int steps = first.max_cycles;
  std::vector<double> pos(2 * n), vel(2 * n);
  for (int t = 0; t < steps; ++t) {
    for (int e = 0; e < ne; ++e) {
      const GoldenStep& g = group[e]->steps[t];
      if (first.continuous) {
        std::copy(g.continuous_actions.begin(), g.continuous_actions.end(),
                  cact.begin() + static_cast<size_t>(e) * n * kActions);
      } else {
        std::copy(g.actions.begin(), g.actions.end(), act.begin() + static_cast<size_t>(e) * n);
      }
    }
    std::string why = env.check_can_step(0, ne);
    if (why.empty())
      why = first.continuous ? env.check_continuous_actions(cact.data(), 0, ne)
                             : env.check_actions(act.data(), 0, ne);
    if (!why.empty()) {
      for (ReplayResult* r : results) note(*r, true, "step " + std::to_string(t + 1) + ": " + why);
      return;
    }
    if (first.continuous) {
      env.step_continuous_rows(0, ne, cact.data());
    } else {
      env.step_rows(0, ne, act.data());
    }
    const std::string at = " at step " + std::to_string(t + 1);
    for (int e = 0; e < ne; ++e) {
      const GoldenCase& c = *group[e];
      const GoldenStep& g = c.steps[t];
      ReplayResult& r = *results[e];
      ReplayDeviation& d = r.dev;
      env.get_state(e, pos.data(), vel.data(), nullptr);
      auto track = [&](double& field, double value, const char* name) {
        field = value;
        note(r, !(field <= tol.abs), name + at);
      };
      track(d.agent_pos, max_abs_diff(pos.data(), g.agent_pos, 0, 2 * n, d.agent_pos), "agent_pos");
      track(d.agent_vel, max_abs_diff(vel.data(), g.agent_vel, 0, 2 * n, d.agent_vel), "agent_vel");
      double rew[64];
      std::vector<double> rew_big;
      double* rp = rew;
      if (n > 64) {
        rew_big.resize(n);
        rp = rew_big.data();
      }
      for (int i = 0; i < n; ++i) {
        rp[i] = c.local_ratio == env.local_ratio() ? env.rewards()[e * n + i]
                                                   : env.reward_at(e, i, c.local_ratio);
      }
      track(d.rewards, max_abs_diff(rp, g.rewards, 0, n, d.rewards), "rewards");
      track(d.local_reward,
            max_abs_diff(env.local_reward() + static_cast<size_t>(e) * n, g.local_reward, 0, n,
                         d.local_reward),
            "local_reward");
      track(d.global_reward,
            max_abs_diff(env.global_reward() + e, {g.global_reward}, 0, 1, d.global_reward),
            "global_reward");
      if (env.colliding_pairs()[e] != g.colliding_pairs) {
        ++d.colliding_pairs_mismatches;
        note(r, true, "colliding_pairs" + at);
      }
      for (int i = 0; i < n; ++i) {
        if (env.truncated()[e] != g.truncations[i]) {
          ++d.truncation_mismatches;
          note(r, true, "truncations" + at);
        }
        if (g.terminations[i] != 0) {  // simple_spread never terminates
          ++d.termination_mismatches;
          note(r, true, "terminations" + at);
        }
      }
    }
    compare_obs(t + 1);
  }
  for (int e = 0; e < ne; ++e) {
    ReplayResult& r = *results[e];
    r.refused_after_end = !env.check_can_step(e, e + 1).empty();
    note(r, !r.refused_after_end, "a step after the last record was not refused");
    r.pass = r.failure.empty();
  }
}

}  // namespace

std::string parse_golden(const std::string& text, const std::string& name, GoldenCase* out) {
  Result<json> parsed = parse_json(text);
  if (!parsed.ok()) return name + ": invalid JSON: " + parsed.status().message();
  const json& root = parsed.value();
  Parser p{name, ""};
  GoldenCase c;
  c.path = name;
  if (!parse_case(root, p, &c)) return p.err;
  *out = std::move(c);
  return "";
}

std::string load_golden(const std::string& path, GoldenCase* out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return path + ": cannot open file";
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_golden(ss.str(), path, out);
}

ReplayResult replay(const GoldenCase& c, const ReplayTolerance& tol) {
  ReplayResult r;
  replay_group({&c}, tol, {&r});
  return r;
}

std::vector<ReplayResult> replay_batch(const std::vector<const GoldenCase*>& cases,
                                       const ReplayTolerance& tol) {
  std::vector<ReplayResult> results(cases.size());
  std::map<std::tuple<int, int, bool>, std::vector<size_t>> groups;
  for (size_t i = 0; i < cases.size(); ++i)
    groups[{cases[i]->agents, cases[i]->max_cycles, cases[i]->continuous}].push_back(i);
  for (const auto& [key, members] : groups) {
    std::vector<const GoldenCase*> g;
    std::vector<ReplayResult*> rs;
    for (size_t i : members) {
      g.push_back(cases[i]);
      rs.push_back(&results[i]);
    }
    replay_group(g, tol, rs);
  }
  return results;
}

std::string golden_report_json(const std::vector<ReplayResult>& results) {
  json cases = json::array();
  bool all = true;
  for (const ReplayResult& r : results) {
    all = all && r.pass;
    cases.push_back({{"case_id", r.case_id},
                     {"path", r.path},
                     {"agents", r.agents},
                     {"steps", r.steps},
                     {"continuous", r.continuous},
                     {"batch_size", r.batch_size},
                     {"pass", r.pass},
                     {"failure", r.failure},
                     {"max_abs",
                      {{"agent_pos", r.dev.agent_pos},
                       {"agent_vel", r.dev.agent_vel},
                       {"rewards", r.dev.rewards},
                       {"global_reward", r.dev.global_reward},
                       {"local_reward", r.dev.local_reward},
                       {"obs_f64", r.dev.obs_f64},
                       {"obs", r.dev.obs_abs}}},
                     {"obs_f32_ulps", r.dev.obs_ulps},
                     {"colliding_pairs_mismatches", r.dev.colliding_pairs_mismatches},
                     {"truncation_mismatches", r.dev.truncation_mismatches},
                     {"termination_mismatches", r.dev.termination_mismatches},
                     {"refused_after_end", r.refused_after_end}});
  }
  json out = {{"check", "env"}, {"pass", all}, {"cases", cases}};
  return out.dump();
}

std::string golden_report_text(const std::vector<ReplayResult>& results) {
  std::ostringstream s;
  int passed = 0;
  for (const ReplayResult& r : results) {
    passed += r.pass ? 1 : 0;
    s << (r.pass ? "PASS " : "FAIL ") << r.case_id << " (N=" << r.agents << ", " << r.steps
      << " steps" << (r.continuous ? ", continuous" : "") << ", batch " << r.batch_size
      << ")  max|d| pos " << r.dev.agent_pos << " vel " << r.dev.agent_vel << " rew "
      << r.dev.rewards << " G " << r.dev.global_reward << " C " << r.dev.local_reward << " obs64 "
      << r.dev.obs_f64 << " obs " << r.dev.obs_abs << " (" << r.dev.obs_ulps
      << " ulp)  pairs/trunc mismatches " << r.dev.colliding_pairs_mismatches << "/"
      << r.dev.truncation_mismatches;
    if (!r.pass) s << "  first failure: " << r.failure;
    s << "\n";
  }
  s << passed << "/" << results.size() << " golden cases pass\n";
  return s.str();
}

int run_env_check(const std::vector<std::string>& paths, bool json_out, bool batch,
                  std::ostream& out, std::ostream& err) {
  std::vector<GoldenCase> cases(paths.size());
  for (size_t i = 0; i < paths.size(); ++i) {
    if (std::string m = load_golden(paths[i], &cases[i]); !m.empty()) {
      err << "error: " << m << "\n";
      return 1;  // docs/cli.md: 1 on any problem
    }
  }
  std::vector<ReplayResult> results;
  if (batch) {
    std::vector<const GoldenCase*> ptrs;
    for (const GoldenCase& c : cases) ptrs.push_back(&c);
    results = replay_batch(ptrs);
  } else {
    for (const GoldenCase& c : cases) results.push_back(replay(c));
  }
  out << (json_out ? golden_report_json(results) + "\n" : golden_report_text(results));
  for (const ReplayResult& r : results)
    if (!r.pass) return 1;
  return 0;
}

}  // namespace mf::env
