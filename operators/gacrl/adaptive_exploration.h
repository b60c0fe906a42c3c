// GACRL's adaptive exploration: a coefficient (the entropy bonus) that follows task performance.
// Each schedule episode folds a performance figure (e.g. the mean landmarks_covered_tau of its
// episodes, or minus the min landmark distance: the coverage within 0.1 is near zero early) into
// two exponential moving averages, a fast one (the recent performance) and a slow baseline; when
// the fast average leads the baseline by more than `tolerance` (performance is improving on the
// baseline's time scale) the coefficient decays, when it does not (a stall or a fall) it rises,
// always within [low, high]. Comparing successive values of one average instead would call a
// slow steady improvement a stall, since per-episode gains drown in the episode noise. A pure
// function of the sequence of figures; its state goes into checkpoints, so a resumed run continues
// exactly.
#pragma once

#include <cstdint>
#include <string>

#include "base/state_dict.h"
#include "base/status.h"

namespace mf::gacrl {

struct AdaptiveExplorationConfig {
  double initial = 0.01;
  double low = 0.001, high = 0.03;
  double smoothing = 0.2;            // fast EMA weight of the newest figure
  double baseline_smoothing = 0.02;  // slow EMA weight (<= smoothing)
  double raise = 1.1;                // factor when the average stalls or falls
  double decay = 0.95;               // factor when it improves
  double tolerance = 1e-3;
  std::string check() const;  // "" when valid
};

class AdaptiveExploration {
 public:
  explicit AdaptiveExploration(const AdaptiveExplorationConfig& c);
  double value() const { return value_; }
  double average() const { return ema_; }
  double baseline() const { return baseline_; }
  int64_t updates() const { return updates_; }
  // Folds one figure; returns the new coefficient.
  double update(double performance);
  // prefix + ".value", ".average", ".baseline", ".updates" (bit-exact round trip).
  void save(StateDict& dict, const std::string& prefix) const;
  Status load(const StateDict& dict, const std::string& prefix);

 private:
  AdaptiveExplorationConfig c_;
  double value_, ema_ = 0.0, baseline_ = 0.0;
  int64_t updates_ = 0;
};

}  // namespace mf::gacrl
