#include "operators/gacrl/adaptive_exploration.h"

#include <algorithm>

namespace mf::gacrl {

std::string AdaptiveExplorationConfig::check() const {
  if (!(low > 0 && low <= high)) return "need 0 < low <= high";
  if (!(initial >= low && initial <= high)) return "initial must lie in [low, high]";
  if (!(smoothing > 0 && smoothing <= 1)) return "smoothing must be in (0, 1]";
  if (!(baseline_smoothing > 0 && baseline_smoothing <= smoothing))
    return "baseline_smoothing must be in (0, smoothing]";
  if (!(raise >= 1 && decay > 0 && decay <= 1)) return "need raise >= 1 and 0 < decay <= 1";
  if (!(tolerance >= 0)) return "tolerance must be >= 0";
  return "";
}

AdaptiveExploration::AdaptiveExploration(const AdaptiveExplorationConfig& c)
    : c_(c), value_(c.initial) {}

double AdaptiveExploration::update(double performance) {
  if (updates_ == 0) {
    ema_ = baseline_ = performance;  // the first figure starts both; nothing to compare yet
  } else {
    ema_ = (1.0 - c_.smoothing) * ema_ + c_.smoothing * performance;
    baseline_ = (1.0 - c_.baseline_smoothing) * baseline_ + c_.baseline_smoothing * performance;
    value_ = std::clamp(value_ * (ema_ > baseline_ + c_.tolerance ? c_.decay : c_.raise), c_.low,
                        c_.high);
  }
  ++updates_;
  return value_;
}

void AdaptiveExploration::save(StateDict& dict, const std::string& p) const {
  dict.scalars[p + ".value"] = value_;
  dict.scalars[p + ".average"] = ema_;
  dict.scalars[p + ".baseline"] = baseline_;
  dict.ints[p + ".updates"] = updates_;
}

Status AdaptiveExploration::load(const StateDict& dict, const std::string& p) {
  double value = 0, average = 0, baseline = 0;
  int64_t updates = 0;
  MF_RETURN_IF_ERROR(dict.get_scalar(p + ".value", value));
  MF_RETURN_IF_ERROR(dict.get_scalar(p + ".average", average));
  MF_RETURN_IF_ERROR(dict.get_scalar(p + ".baseline", baseline));
  MF_RETURN_IF_ERROR(dict.get_int(p + ".updates", updates));
  value_ = value;
  ema_ = average;
  baseline_ = baseline;
  updates_ = updates;
  return Status();
}

}  // namespace mf::gacrl
