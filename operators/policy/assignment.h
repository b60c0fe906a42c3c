// Minimum-cost assignment of N agents to N landmarks (square cost matrix, row-major,
// cost[i*n + j] = cost of giving landmark j to agent i).
#pragma once

#include <cstdint>
#include <vector>

namespace mf::policy {

// Workspace of the Hungarian method, sized once for n (reused without allocation).
class AssignmentWorkspace {
 public:
  explicit AssignmentWorkspace(int n = 0) { resize(n); }
  void resize(int n);
  int size() const { return n_; }

 private:
  friend double solve_assignment(int n, const double* cost, int32_t* agent_to_landmark,
                                 AssignmentWorkspace& ws);
  int n_ = 0;
  std::vector<double> u_, v_, min_;
  std::vector<int32_t> match_, way_;
  std::vector<uint8_t> used_;
};

// Exact minimum-total-cost assignment (Hungarian method with potentials, O(n^3)); writes the
// landmark of each agent and returns the total cost. Precondition: ws.size() == n.
double solve_assignment(int n, const double* cost, int32_t* agent_to_landmark,
                        AssignmentWorkspace& ws);

// Exhaustive search over all n! permutations (reference for tests; n <= 10).
double solve_assignment_brute_force(int n, const double* cost, int32_t* agent_to_landmark);

}  // namespace mf::policy
