#include "operators/curriculum/schedule.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mf::curriculum {
namespace {

TEST(LinearSchedule, HitsBothEndpointsAndTheMidpoint) {
  const Schedule s = Schedule::linear(1.0, 0.5, 1500);
  EXPECT_DOUBLE_EQ(s.value_at(0), 1.0);
  EXPECT_DOUBLE_EQ(s.value_at(750), 0.75);
  EXPECT_DOUBLE_EQ(s.value_at(1500), 0.5);
  EXPECT_DOUBLE_EQ(s.final_value(), 0.5);
}

TEST(LinearSchedule, ClampsPastDecayEpisodes) {
  const Schedule s = Schedule::linear(0.5, 0.15, 100);
  EXPECT_DOUBLE_EQ(s.value_at(100), 0.15);
  EXPECT_DOUBLE_EQ(s.value_at(101), 0.15);
  EXPECT_DOUBLE_EQ(s.value_at(1000000), 0.15);
  EXPECT_NEAR(s.value_at(40), 0.5 - 0.35 * 0.4, 1e-15);
}

TEST(LinearSchedule, TreatsNegativeEpisodesAsZero) {
  EXPECT_DOUBLE_EQ(Schedule::linear(1.0, 0.5, 10).value_at(-5), 1.0);
}

TEST(ExponentialSchedule, StartsAtV0AndDecaysTowardV1) {
  const Schedule s = Schedule::exponential(1.0, 0.5, 300);
  EXPECT_DOUBLE_EQ(s.value_at(0), 1.0);
  EXPECT_NEAR(s.value_at(300), 0.5 + 0.5 * std::exp(-1.0), 1e-15);
  EXPECT_NEAR(s.value_at(100000), 0.5, 1e-15);
  EXPECT_GT(s.value_at(299), s.value_at(300));
  EXPECT_DOUBLE_EQ(s.final_value(), 0.5);
}

TEST(ExponentialSchedule, CanIncrease) {
  const Schedule s = Schedule::exponential(0.0, 2.0, 10);
  EXPECT_NEAR(s.value_at(10), 2.0 - 2.0 * std::exp(-1.0), 1e-15);
}

TEST(ConstantSchedule, NeverChanges) {
  const Schedule s = Schedule::constant(0.25);
  EXPECT_EQ(s.value_at(0), 0.25);
  EXPECT_EQ(s.value_at(12345), 0.25);
}

TEST(ScheduleCheck, RejectsNonPositiveParameters) {
  EXPECT_EQ(Schedule::linear(1, 0, 0).check(), "decay_episodes must be a positive number");
  EXPECT_EQ(Schedule::exponential(1, 0, -1).check(), "time_constant must be a positive number");
  EXPECT_EQ(Schedule::linear(1, 0, 10).check(), "");
}

TEST(ScheduleKindNames, RoundTrip) {
  for (ScheduleKind k :
       {ScheduleKind::kLinear, ScheduleKind::kExponential, ScheduleKind::kConstant}) {
    ScheduleKind parsed = ScheduleKind::kConstant;
    ASSERT_TRUE(parse_schedule_kind(to_string(k), &parsed));
    EXPECT_EQ(parsed, k);
  }
  ScheduleKind parsed = ScheduleKind::kLinear;
  EXPECT_FALSE(parse_schedule_kind("cosine", &parsed));
}

}  // namespace
}  // namespace mf::curriculum
