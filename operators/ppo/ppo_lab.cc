// mf_ppo_lab: command-line experiments with the plain PPO loop (trainer.h), for the lab log in
// docs/learning.md. Arguments are key=value pairs (see usage()); it prints one line every
// `log` iterations (training means and update statistics), a greedy evaluation every `eval_every`
// iterations (training wall time excluded from the clock: `train_s` is the cumulative time spent
// in iterate()), and a final greedy evaluation with mean +- std over the episodes.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "operators/ppo/trainer.h"

namespace {

using mf::ppo::CriticKind;
using mf::ppo::TrainConfig;

void usage() {
  std::fprintf(
      stderr,
      "mf_ppo_lab key=value ...\n"
      "  algo=mappo|ippo envs iters seed threads max_cycles block_envs\n"
      "  lr lr_actor lr_critic epochs minibatches clip value_clip (0 = off) huber\n"
      "  entropy gamma lambda hidden layers critic_hidden grad_norm value_norm(0/1)\n"
      "  norm_inputs(0/1) feature_norm(0/1) adv_norm(0/1) agent_id(0/1) critic_agent_id(0/1)\n"
      "  local_ratio shaping(0/1) tau curriculum(json) lr_final\n"
      "  log eval_every eval_episodes target (stop at greedy eval >= target)\n"
      "  watch_from (print ValueNorm statistics and max |param| from that iteration)\n");
}

struct Stats {
  double mean = 0, sd = 0;
};

Stats stats(const std::vector<double>& v) {
  Stats s;
  if (v.empty()) return s;
  for (double x : v) s.mean += x;
  s.mean /= static_cast<double>(v.size());
  for (double x : v) s.sd += (x - s.mean) * (x - s.mean);
  s.sd = v.size() > 1 ? std::sqrt(s.sd / static_cast<double>(v.size() - 1)) : 0.0;
  return s;
}

void print_eval(const char* tag, const std::vector<mf::metrics::EpisodeMetrics>& ev) {
  std::vector<double> ret, cov, mind, coll;
  for (const auto& e : ev) {
    ret.push_back(e.raw_return);
    cov.push_back(e.landmarks_covered);
    mind.push_back(e.min_landmark_distance);
    coll.push_back(e.collision_rate);
  }
  const Stats a = stats(ret), b = stats(cov), c = stats(mind), d = stats(coll);
  std::printf(
      "%s n=%zu raw_return %.3f +- %.3f covered %.3f +- %.3f min_dist %.4f +- %.4f "
      "collision_rate %.4f +- %.4f\n",
      tag, ev.size(), a.mean, a.sd, b.mean, b.sd, c.mean, c.sd, d.mean, d.sd);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  TrainConfig c;
  c.iterations = 100;
  int log_every = 10, eval_every = 0;
  int64_t watch_from = -1;  // from this iteration on: print ValueNorm stats and max |param|
  double lr_final = -1.0;   // linear decay of both learning rates to this value (< 0 = off)
  double target = 0.0;
  bool has_target = false;
  c.eval_episodes = 100;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    const size_t eq = a.find('=');
    if (eq == std::string::npos) {
      usage();
      return 2;
    }
    const std::string k = a.substr(0, eq), v = a.substr(eq + 1);
    const double x = std::atof(v.c_str());
    const int n = std::atoi(v.c_str());
    if (k == "algo") {
      if (v != "mappo" && v != "ippo") {
        usage();
        return 2;
      }
      c.ppo.critic = v == "mappo" ? CriticKind::kCentralised : CriticKind::kIndependent;
    } else if (k == "envs")
      c.envs = n;
    else if (k == "iters")
      c.iterations = n;
    else if (k == "seed")
      c.seed = static_cast<uint64_t>(n);
    else if (k == "threads")
      c.threads = n;
    else if (k == "max_cycles")
      c.max_cycles = n;
    else if (k == "block_envs")
      c.block_envs = n;
    else if (k == "lr")
      c.ppo.lr_actor = c.ppo.lr_critic = x;
    else if (k == "lr_actor")
      c.ppo.lr_actor = x;
    else if (k == "lr_critic")
      c.ppo.lr_critic = x;
    else if (k == "lr_final")
      lr_final = x;
    else if (k == "epochs")
      c.ppo.epochs = n;
    else if (k == "minibatches")
      c.ppo.minibatches = n;
    else if (k == "clip")
      c.ppo.clip = x;
    else if (k == "value_clip") {
      c.ppo.use_value_clip = x > 0;
      if (x > 0) c.ppo.value_clip = x;
    } else if (k == "huber")
      c.ppo.huber_delta = x;
    else if (k == "entropy")
      c.ppo.entropy_coef = x;
    else if (k == "gamma")
      c.ppo.gamma = x;
    else if (k == "lambda")
      c.ppo.gae_lambda = x;
    else if (k == "hidden")
      c.ppo.actor_net.hidden = c.ppo.critic_net.hidden = n;
    else if (k == "critic_hidden")
      c.ppo.critic_net.hidden = n;
    else if (k == "layers")
      c.ppo.actor_net.layers = c.ppo.critic_net.layers = n;
    else if (k == "grad_norm")
      c.ppo.max_grad_norm = x;
    else if (k == "value_norm")
      c.ppo.use_value_norm = n != 0;
    else if (k == "feature_norm")
      c.ppo.feature_norm = n != 0;
    else if (k == "norm_inputs")
      c.ppo.normalize_inputs = n != 0;
    else if (k == "adv_norm")
      c.ppo.normalize_advantages = n != 0;
    else if (k == "agent_id")
      c.ppo.actor_agent_id = n != 0;
    else if (k == "critic_agent_id")
      c.ppo.critic_agent_id = n != 0;
    else if (k == "local_ratio")
      c.local_ratio = x;
    else if (k == "shaping")
      c.shaping = n != 0;
    else if (k == "tau")
      c.coverage_threshold = x;
    else if (k == "curriculum")
      c.curriculum = v;
    else if (k == "log")
      log_every = n;
    else if (k == "eval_every")
      eval_every = n;
    else if (k == "eval_episodes")
      c.eval_episodes = n;
    else if (k == "watch_from")
      watch_from = n;
    else if (k == "target") {
      target = x;
      has_target = true;
    } else {
      std::fprintf(stderr, "unknown key '%s'\n", k.c_str());
      usage();
      return 2;
    }
  }
  if (std::string e = c.check(); !e.empty()) {
    std::fprintf(stderr, "config: %s\n", e.c_str());
    return 2;
  }
  mf::ppo::PpoTrainer trainer(c);
  double train_s = 0.0;
  std::vector<mf::metrics::EpisodeMetrics> window;
  for (int64_t it = 0; it < c.iterations; ++it) {
    if (lr_final >= 0.0) {
      const double f = static_cast<double>(it) / static_cast<double>(c.iterations);
      trainer.actor().set_lr(c.ppo.lr_actor + (lr_final - c.ppo.lr_actor) * f);
      trainer.critic().set_lr(c.ppo.lr_critic + (lr_final - c.ppo.lr_critic) * f);
    }
    const auto t0 = std::chrono::steady_clock::now();
    mf::ppo::IterationStats st = trainer.iterate();
    train_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (watch_from >= 0 && it + 1 >= watch_from) {
      auto max_abs = [](const mf::nn::ParamStore<float>& ps) {
        double m = 0.0;
        for (size_t j = 0; j < ps.size(); ++j)
          m = std::max(m, static_cast<double>(std::abs(ps.values()[j])));
        return m;
      };
      const mf::rl::RunningNorm& vn = trainer.critic().value_norm_mut();
      std::printf(
          "watch it %ld vn_mean %.4f vn_std %.4f max|actor| %.4g max|critic| %.4g ret %.3f vl "
          "%.4f\n",
          static_cast<long>(it + 1), vn.mean(0), vn.stddev(0), max_abs(trainer.actor().params()),
          max_abs(trainer.critic().params()), st.mean.raw_return, st.critic.value_loss);
    }
    if (log_every > 0 && ((it + 1) % log_every == 0 || it == 0)) {
      std::printf(
          "it %ld steps %ld train_s %.2f ret %.3f cov %.3f | pl %.4f ent %.3f kl %.4f clipf %.3f "
          "agn %.3f | vl %.4f vclip %.3f cgn %.3f\n",
          static_cast<long>(it + 1), static_cast<long>((it + 1) * c.envs * c.max_cycles), train_s,
          st.mean.raw_return, st.mean.landmarks_covered, st.actor.policy_loss, st.actor.entropy,
          st.actor.approx_kl, st.actor.clip_fraction, st.actor.grad_norm, st.critic.value_loss,
          st.critic.clip_fraction, st.critic.grad_norm);
      std::fflush(stdout);
    }
    if (eval_every > 0 && (it + 1) % eval_every == 0) {
      auto ev = trainer.evaluate(c.eval_episodes);
      char tag[96];
      std::snprintf(tag, sizeof tag, "eval it %ld steps %ld train_s %.3f",
                    static_cast<long>(it + 1), static_cast<long>((it + 1) * c.envs * c.max_cycles),
                    train_s);
      print_eval(tag, ev);
      if (has_target && mf::ppo::mean_metrics(ev).raw_return >= target) {
        std::printf("target %.2f reached at train_s %.3f\n", target, train_s);
        return 0;
      }
    }
  }
  char tag[64];
  std::snprintf(tag, sizeof tag, "final train_s %.2f", train_s);
  print_eval(tag, trainer.evaluate(c.eval_episodes));
  return 0;
}
