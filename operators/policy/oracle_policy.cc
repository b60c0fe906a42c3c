#include "operators/policy/oracle_policy.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "base/portable_math.h"
#include "operators/env/simple_spread.h"
#include "operators/policy/assignment.h"

namespace mf::policy {
namespace {

constexpr double kDt = 0.1;
constexpr double kKeep = 0.75;
constexpr double kPush = 5.0;
constexpr double kRest = 0.4;  // coasting rest point: p + 0.4 v (sum of 0.1 * 0.75^k)
constexpr double kDistMin = 0.3;
constexpr double kMargin = 0.001;
constexpr double kContact = 100.0;
// Contact forces are below 1e-14 for gaps beyond this; skip them in the lookahead.
constexpr double kContactReach = kDistMin + 0.03;
constexpr double kAx[5] = {0.0, -1.0, 1.0, 0.0, 0.0};
constexpr double kAy[5] = {0.0, 0.0, 0.0, -1.0, 1.0};

}  // namespace

AssignmentOracle::AssignmentOracle(int envs, int agents, const OracleOptions& options)
    : envs_(envs), agents_(agents), options_(options) {
  options_.horizon = std::clamp(options_.horizon, 1, kMaxHorizon);
  const size_t rows = static_cast<size_t>(envs) * static_cast<size_t>(agents);
  assignment_.assign(rows, 0);
  for (size_t r = 0; r < rows; ++r) assignment_[r] = static_cast<int32_t>(r % agents);
  pred_x_.assign(rows * static_cast<size_t>(options_.horizon + 2), 0.0);
  pred_y_.assign(pred_x_.size(), 0.0);
}

void AssignmentOracle::assign_rows(int begin, int end, const double* agent_x, const double* agent_y,
                                   const double* landmark_x, const double* landmark_y) {
  const int n = agents_;
  AssignmentWorkspace ws(n);
  std::vector<double> cost(static_cast<size_t>(n) * n);
  for (int e = begin; e < end; ++e) {
    const int64_t row = static_cast<int64_t>(e) * n;
    for (int i = 0; i < n; ++i) {
      for (int l = 0; l < n; ++l) {
        const double dx = agent_x[row + i] - landmark_x[row + l];
        const double dy = agent_y[row + i] - landmark_y[row + l];
        cost[i * n + l] = std::sqrt(dx * dx + dy * dy);
      }
    }
    solve_assignment(n, cost.data(), assignment_.data() + row, ws);
  }
}

double AssignmentOracle::contact_cost_and_force(int env, int agent, int k, double x, double y,
                                                double* fx, double* fy) const {
  const int n = agents_;
  const int stride = options_.horizon + 2;
  const double r2 = options_.collision_radius * options_.collision_radius;
  double overlaps = 0.0;
  double sx = 0.0;
  double sy = 0.0;
  for (int j = 0; j < n; ++j) {
    if (j == agent) continue;
    const int64_t p = (static_cast<int64_t>(env) * n + j) * stride + k;
    const double dx = x - pred_x_[p];
    const double dy = y - pred_y_[p];
    const double d2 = dx * dx + dy * dy;
    if (d2 < r2) overlaps += 1.0;
    if (options_.contact_forces && d2 < kContactReach * kContactReach && d2 > 0.0) {
      const double dist = std::sqrt(d2);
      const double v = -(dist - kDistMin) / kMargin;
      const double pen = kMargin * (std::max(v, 0.0) + pmath::log1p(pmath::exp(-std::abs(v))));
      sx += kContact * dx / dist * pen;
      sy += kContact * dy / dist * pen;
    }
  }
  *fx = sx;
  *fy = sy;
  return overlaps * options_.collision_weight;
}

// Cost of the best continuation from `b`, the state after `depth` lookahead steps, given `cost`
// accumulated before it; returns at least `best` when it cannot beat it (branch and bound).
double AssignmentOracle::search(int depth, const Body& b, double cost, double best, int env,
                                int agent, double tx, double ty) const {
  auto dist = [this](double dx, double dy) {
    const double s = dx * dx + dy * dy;
    return options_.squared_distance ? s : std::sqrt(s);
  };
  double fx = 0.0;
  double fy = 0.0;
  cost += dist(b.x - tx, b.y - ty) + contact_cost_and_force(env, agent, depth, b.x, b.y, &fx, &fy);
  if (cost >= best) return best;
  const double nx = b.x + b.vx * kDt;
  const double ny = b.y + b.vy * kDt;
  if (depth == options_.horizon) {
    // One more position comes for free (it does not depend on the next action); then the point
    // where the agent would come to rest if it coasted from here.
    double gx = 0.0;
    double gy = 0.0;
    cost +=
        dist(nx - tx, ny - ty) + contact_cost_and_force(env, agent, depth + 1, nx, ny, &gx, &gy);
    cost += options_.rest_weight * dist(b.x + kRest * b.vx - tx, b.y + kRest * b.vy - ty);
    return std::min(cost, best);
  }
  for (int a = 0; a < 5; ++a) {
    const Body c{nx, ny, b.vx * kKeep + (kAx[a] * kPush + fx) * kDt,
                 b.vy * kKeep + (kAy[a] * kPush + fy) * kDt};
    best = search(depth + 1, c, cost, best, env, agent, tx, ty);
  }
  return best;
}

void AssignmentOracle::act_rows(int begin, int end, const double* agent_x, const double* agent_y,
                                const double* agent_vx, const double* agent_vy,
                                const double* landmark_x, const double* landmark_y,
                                int32_t* actions) {
  const int n = agents_;
  const int h = options_.horizon;
  const int stride = h + 2;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (int e = begin; e < end; ++e) {
    const int64_t row = static_cast<int64_t>(e) * n;
    // The others' coasting predictions for lookahead steps 0..h+1.
    for (int j = 0; j < n; ++j) {
      double x = agent_x[row + j];
      double y = agent_y[row + j];
      double vx = agent_vx[row + j];
      double vy = agent_vy[row + j];
      double* px = pred_x_.data() + (row + j) * stride;
      double* py = pred_y_.data() + (row + j) * stride;
      for (int k = 0; k < stride; ++k) {
        px[k] = x;
        py[k] = y;
        x += vx * kDt;
        y += vy * kDt;
        vx *= kKeep;
        vy *= kKeep;
      }
    }
    for (int i = 0; i < n; ++i) {
      const int32_t l = assignment_[row + i];
      const double tx = landmark_x[row + l];
      const double ty = landmark_y[row + l];
      const Body b{agent_x[row + i], agent_y[row + i], agent_vx[row + i], agent_vy[row + i]};
      double fx = 0.0;
      double fy = 0.0;
      contact_cost_and_force(e, i, 0, b.x, b.y, &fx, &fy);
      const double nx = b.x + b.vx * kDt;
      const double ny = b.y + b.vy * kDt;
      double best = kInf;
      int32_t choice = 0;
      for (int a = 0; a < 5; ++a) {
        const Body c{nx, ny, b.vx * kKeep + (kAx[a] * kPush + fx) * kDt,
                     b.vy * kKeep + (kAy[a] * kPush + fy) * kDt};
        const double v = search(1, c, 0.0, best, e, i, tx, ty);
        if (v < best) {
          best = v;
          choice = a;
        }
      }
      actions[row + i] = choice;
    }
  }
}

void AssignmentOracle::assign_rows(const env::SimpleSpread& env, int begin, int end) {
  assign_rows(begin, end, env.agent_x(), env.agent_y(), env.landmark_x(), env.landmark_y());
}

void AssignmentOracle::act_rows(const env::SimpleSpread& env, int begin, int end,
                                int32_t* actions) {
  act_rows(begin, end, env.agent_x(), env.agent_y(), env.agent_vx(), env.agent_vy(),
           env.landmark_x(), env.landmark_y(), actions);
}

}  // namespace mf::policy
