// Assignment oracle for simple_spread: a hand-coded reference policy.
//
// 1. At episode start, agents are assigned to landmarks by minimum total Euclidean distance
//    (exact, Hungarian method; see assignment.h).
// 2. Every step each agent picks the discrete action whose short lookahead is best. The lookahead
//    simulates the spec's dynamics exactly for that agent (p += v dt; v = 0.75 v + 0.1 F,
//    F = 5 e(a) + contact), over every action sequence of `horizon` steps (branch and bound),
//    against the other agents' predicted coasting trajectories (contact forces included).
//    Cost: sum over the lookahead of the distance to the target, the distance of the final rest
//    point p + 0.4 v to the target (damping-aware stopping), and a penalty per predicted overlap
//    (< collision_radius between centres), since collisions are penalised and contact forces
//    push agents off.
// act_rows touches only rows [begin, end) of its own buffers (disjoint row ranges may run
// concurrently) and never allocates.
#pragma once

#include <cstdint>
#include <vector>

namespace mf::env {
class SimpleSpread;
}

namespace mf::policy {

struct OracleOptions {
  int horizon = 3;                // lookahead depth in steps, 1..kMaxHorizon
  double rest_weight = 1.0;       // weight of the final rest-point distance
  double collision_weight = 1.0;  // cost per predicted overlapping pair per lookahead step
  double collision_radius = 0.3;  // overlap distance between centres (the env's 0.3)
  bool contact_forces = true;     // simulate contact forces against the others' predictions
  bool squared_distance = false;  // squared instead of plain distance in the cost
};

class AssignmentOracle {
 public:
  static constexpr int kMaxHorizon = 6;

  AssignmentOracle(int envs, int agents, const OracleOptions& options = {});

  int envs() const { return envs_; }
  int agents() const { return agents_; }
  const OracleOptions& options() const { return options_; }
  // Landmark assigned to agent i of env e, at index e*N + i.
  const int32_t* assignment() const { return assignment_.data(); }

  // Solves the assignment for env rows [begin, end) from SoA arrays (index e*N + i). Call at
  // episode start (allocates a small workspace per call, never per step).
  void assign_rows(int begin, int end, const double* agent_x, const double* agent_y,
                   const double* landmark_x, const double* landmark_y);
  // Chooses actions[e*N + i] for rows [begin, end) from the post-step state.
  void act_rows(int begin, int end, const double* agent_x, const double* agent_y,
                const double* agent_vx, const double* agent_vy, const double* landmark_x,
                const double* landmark_y, int32_t* actions);

  // The same, reading the environment's state.
  void assign_rows(const env::SimpleSpread& env, int begin, int end);
  void act_rows(const env::SimpleSpread& env, int begin, int end, int32_t* actions);

 private:
  struct Body {
    double x, y, vx, vy;
  };
  double search(int depth, const Body& b, double cost, double best, int env, int agent, double tx,
                double ty) const;
  double contact_cost_and_force(int env, int agent, int k, double x, double y, double* fx,
                                double* fy) const;

  int envs_;
  int agents_;
  OracleOptions options_;
  std::vector<int32_t> assignment_;  // [E*N]
  std::vector<double> pred_x_;       // [E*N*(H+2)] others' coasting positions per lookahead step
  std::vector<double> pred_y_;
};

}  // namespace mf::policy
