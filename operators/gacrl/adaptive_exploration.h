// GACRL's adaptive exploration: a coefficient (the entropy bonus, optionally the message
// temperature) that follows task performance. Each schedule episode folds a performance figure
// (e.g. the mean landmarks_covered_tau of its episodes, or minus the min landmark distance: the
// coverage within 0.1 is near zero early) into an exponential moving average; when the average
// improved by more than `tolerance` the coefficient decays, when it stalled or fell it rises,
// always within [low, high]. A pure function of the sequence of figures; its state goes into
// checkpoints, so a resumed run continues exactly.
#pragma once

#include <cstdint>
#include <string>

#include "base/state_dict.h"
#include "base/status.h"

namespace mf::gacrl {

struct AdaptiveExplorationConfig {
  double initial = 0.01;
  double low = 0.001, high = 0.05;
  double smoothing = 0.2;  // EMA weight of the newest figure
  double raise = 1.1;      // factor when the average stalls or falls
  double decay = 0.95;     // factor when it improves
  double tolerance = 1e-3;
  std::string check() const;  // "" when valid
};

class AdaptiveExploration {
 public:
  explicit AdaptiveExploration(const AdaptiveExplorationConfig& c);
  double value() const { return value_; }
  double average() const { return ema_; }
  int64_t updates() const { return updates_; }
  // Folds one figure; returns the new coefficient.
  double update(double performance);
  // prefix + ".value", ".average", ".updates" (bit-exact round trip).
  void save(StateDict& dict, const std::string& prefix) const;
  Status load(const StateDict& dict, const std::string& prefix);

 private:
  AdaptiveExplorationConfig c_;
  double value_, ema_ = 0.0;
  int64_t updates_ = 0;
};

}  // namespace mf::gacrl
