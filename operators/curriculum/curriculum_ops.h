// Graph wrappers of the curriculum (target mf_curriculum_ops): the curriculum.schedule resource
// and the curriculum.decay, curriculum.values and curriculum.shape_reward operators.
//
// How the curriculum reaches the env: curriculum.decay is the only writer of both the schedule
// and the env's local_ratio. It lives in its own graph ("curriculum"), which the schedule runs
// before "reset" in every episode; graphs run one after another, so no node of the step graph
// can observe a half-applied curriculum and the race check has nothing to reconcile. env.step
// then simply uses the env's local_ratio. Readers of the current values (shape_reward for tau,
// curriculum.values for logging) take the curriculum resource read-only.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include "graph/registry.h"
#include "graph/resource.h"
#include "operators/curriculum/curriculum.h"

namespace mf {

// Registers curriculum.schedule (resource), curriculum.decay, curriculum.values and
// curriculum.shape_reward.
Status register_curriculum_operators(Registry& registry);

// Resource "curriculum.schedule": a Curriculum with schedules local_ratio and coverage_threshold,
// and a mode: "train" (values at the current episode) or "final" (always the final values, for
// evaluation). State dict: ints "episode".
class CurriculumResource : public Resource {
 public:
  Status open(const ResourceContext& ctx) override;
  Status save_state(StateDict& out) const override;
  Status load_state(const StateDict& in) override;

  const curriculum::Curriculum& curriculum() const { return curriculum_; }
  bool final_mode() const { return final_; }
  // Moves to training episode `episode` and refreshes the values in force.
  void set_episode(int64_t episode);
  int64_t episode() const { return curriculum_.episode(); }
  // Values in force, in curriculum().names() order.
  const std::vector<double>& values() const { return values_; }
  double local_ratio() const { return values_[local_ratio_index_]; }
  double coverage_threshold() const { return values_[coverage_index_]; }

 private:
  void refresh();
  curriculum::Curriculum curriculum_;
  bool final_ = false;
  std::vector<double> values_;
  size_t local_ratio_index_ = 0;
  size_t coverage_index_ = 0;
};

}  // namespace mf
