#include "operators/policy/assignment.h"

#include <algorithm>
#include <limits>
#include <numeric>

namespace mf::policy {

void AssignmentWorkspace::resize(int n) {
  n_ = n;
  const size_t m = static_cast<size_t>(n) + 1;
  u_.assign(m, 0.0);
  v_.assign(m, 0.0);
  min_.assign(m, 0.0);
  match_.assign(m, 0);
  way_.assign(m, 0);
  used_.assign(m, 0);
}

// Shortest augmenting paths with dual potentials. Rows are agents 1..n, columns landmarks 1..n;
// column 0 is a virtual start. match_[j] is the row matched to column j.
double solve_assignment(int n, const double* cost, int32_t* agent_to_landmark,
                        AssignmentWorkspace& ws) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::fill(ws.u_.begin(), ws.u_.end(), 0.0);
  std::fill(ws.v_.begin(), ws.v_.end(), 0.0);
  std::fill(ws.match_.begin(), ws.match_.end(), 0);
  for (int row = 1; row <= n; ++row) {
    ws.match_[0] = row;
    int col0 = 0;
    std::fill(ws.min_.begin(), ws.min_.end(), kInf);
    std::fill(ws.used_.begin(), ws.used_.end(), 0);
    do {
      ws.used_[col0] = 1;
      const int r = ws.match_[col0];
      double delta = kInf;
      int next = 0;
      for (int j = 1; j <= n; ++j) {
        if (ws.used_[j]) continue;
        const double reduced = cost[(r - 1) * n + (j - 1)] - ws.u_[r] - ws.v_[j];
        if (reduced < ws.min_[j]) {
          ws.min_[j] = reduced;
          ws.way_[j] = col0;
        }
        if (ws.min_[j] < delta) {
          delta = ws.min_[j];
          next = j;
        }
      }
      for (int j = 0; j <= n; ++j) {
        if (ws.used_[j]) {
          ws.u_[ws.match_[j]] += delta;
          ws.v_[j] -= delta;
        } else {
          ws.min_[j] -= delta;
        }
      }
      col0 = next;
    } while (ws.match_[col0] != 0);
    // Flip the augmenting path back to the start.
    do {
      const int prev = ws.way_[col0];
      ws.match_[col0] = ws.match_[prev];
      col0 = prev;
    } while (col0 != 0);
  }
  double total = 0.0;
  for (int j = 1; j <= n; ++j) {
    const int agent = ws.match_[j] - 1;
    agent_to_landmark[agent] = j - 1;
  }
  for (int i = 0; i < n; ++i) total += cost[i * n + agent_to_landmark[i]];
  return total;
}

double solve_assignment_brute_force(int n, const double* cost, int32_t* agent_to_landmark) {
  std::vector<int32_t> perm(static_cast<size_t>(n));
  std::iota(perm.begin(), perm.end(), 0);
  double best = std::numeric_limits<double>::infinity();
  do {
    double total = 0.0;
    for (int i = 0; i < n; ++i) total += cost[i * n + perm[i]];
    if (total < best) {
      best = total;
      std::copy(perm.begin(), perm.end(), agent_to_landmark);
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  return best;
}

}  // namespace mf::policy
