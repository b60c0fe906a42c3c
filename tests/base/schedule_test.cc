#include "base/schedule.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mf {
namespace {

using nlohmann::json;

TEST(Schedule, ConstantLinearExponentialCosine) {
  EXPECT_EQ(Schedule::constant(0.3).value_at(int64_t{1000}), 0.3);
  const Schedule l = Schedule::linear(1.0, 0.5, 100);
  EXPECT_EQ(l.value_at(int64_t{0}), 1.0);
  EXPECT_DOUBLE_EQ(l.value_at(int64_t{50}), 0.75);
  EXPECT_EQ(l.value_at(int64_t{100}), 0.5);
  EXPECT_EQ(l.value_at(int64_t{1000}), 0.5);
  EXPECT_EQ(l.value_at(int64_t{-5}), 1.0);  // negative positions count as 0
  const Schedule e = Schedule::exponential(1.0, 0.0, 10);
  EXPECT_DOUBLE_EQ(e.value_at(int64_t{10}), std::exp(-1.0));
  EXPECT_EQ(e.final_value(), 0.0);
  const Schedule c = Schedule::cosine(1.0, 0.0, 10);
  EXPECT_DOUBLE_EQ(c.value_at(int64_t{5}), 0.5);
  EXPECT_NEAR(c.value_at(int64_t{10}), 0.0, 1e-15);
  EXPECT_NEAR(c.value_at(int64_t{20}), 0.0, 1e-15);
}

// The earlier schedules (curriculum linear, the PPO plugin's linear lr decay) computed
// v0 + (v1 - v0) * min(1, e / E); the one schedule must give the same bits.
TEST(Schedule, LinearIsBitwiseTheEarlierFormula) {
  const double v0 = 7e-4, v1 = 0.0, span = 12500;
  const Schedule s = Schedule::linear(v0, v1, span);
  for (int64_t e : {0, 1, 7, 333, 6250, 12499, 12500, 20000}) {
    const double f = std::min(1.0, static_cast<double>(e) / span);
    EXPECT_EQ(s.value_at(e), v0 + (v1 - v0) * f) << e;
  }
}

TEST(Schedule, PiecewiseInterpolatesAndHoldsTheEnds) {
  const Schedule p = Schedule::piecewise({{0, 1.0}, {100, 0.1}, {200, 0.05}});
  EXPECT_EQ(p.value_at(int64_t{0}), 1.0);
  EXPECT_DOUBLE_EQ(p.value_at(int64_t{50}), 0.55);
  EXPECT_EQ(p.value_at(int64_t{100}), 0.1);
  EXPECT_DOUBLE_EQ(p.value_at(int64_t{150}), 0.075);
  EXPECT_EQ(p.value_at(int64_t{10000}), 0.05);
  EXPECT_EQ(p.final_value(), 0.05);
  // A step: two points at the same position jump there.
  const Schedule step = Schedule::piecewise({{0, 1.0}, {10, 1.0}, {10, 0.0}});
  EXPECT_EQ(step.value_at(int64_t{9}), 1.0);
  EXPECT_EQ(step.value_at(int64_t{11}), 0.0);
}

// The removed nn::LrSchedule's linear warm-up (lr (k + 1) / W for update k < W) followed by a
// linear decay is a piecewise schedule: base 1, warm-up 2 updates, decay to 0 at update 12.
TEST(Schedule, WarmupThenDecayIsPiecewise) {
  const Schedule w = Schedule::piecewise({{0, 0.5}, {1, 1.0}, {2, 1.0}, {12, 0.0}});
  EXPECT_EQ(w.value_at(0), 0.5);
  EXPECT_EQ(w.value_at(1), 1.0);
  EXPECT_EQ(w.value_at(2), 1.0);
  EXPECT_EQ(w.value_at(7), 0.5);
  EXPECT_EQ(w.value_at(40), 0.0);
}

// Plain int positions resolve to the integer overload (and give the double overload's value).
TEST(Schedule, IntegerPositionsOfAnyWidth) {
  const Schedule l = Schedule::linear(1.0, 0.0, 10);
  EXPECT_EQ(l.value_at(5), l.value_at(5.0));
  EXPECT_EQ(l.value_at(uint32_t{5}), 0.5);
}

TEST(Schedule, CheckRefusesUnusableSchedules) {
  EXPECT_EQ(Schedule::linear(1, 0, 10).check(), "");
  EXPECT_NE(Schedule::linear(1, 0, 0).check(), "");
  EXPECT_EQ(Schedule::exponential(1, 0, -1).check(), "span must be a positive number");
  EXPECT_NE(Schedule::linear(NAN, 0, 1).check(), "");
  EXPECT_NE(Schedule::piecewise({}).check(), "");
  EXPECT_NE(Schedule::piecewise({{10, 1}, {5, 0}}).check(), "");
}

TEST(Schedule, JsonRoundTripAndErrorsWithPointers) {
  for (const json& j : {json(0.5), json{{"kind", "linear"}, {"values", {1.0, 0.05}}, {"span", 1e6}},
                        json{{"kind", "exponential"}, {"values", {1.0, 0.5}}, {"span", 300}},
                        json{{"kind", "cosine"}, {"values", {1e-3, 0.0}}, {"span", 100}},
                        json{{"kind", "piecewise"}, {"points", {{0, 1.0}, {5e5, 0.05}}}}}) {
    Result<Schedule> s = schedule_from_json(j, "/resources/agent/params/epsilon");
    ASSERT_TRUE(s.ok()) << j.dump() << ": " << s.status().message();
    Result<Schedule> again = schedule_from_json(schedule_to_json(s.value()), "");
    ASSERT_TRUE(again.ok());
    for (int64_t x : {0, 10, 1000, 1000000})
      EXPECT_EQ(again.value().value_at(x), s.value().value_at(x)) << j.dump();
  }
  auto message = [](const json& j) { return schedule_from_json(j, "/p/eps").status().message(); };
  EXPECT_EQ(message(json{{"kind", "linear"}, {"values", {1, 0}}}),
            "/p/eps/span: expected a positive number");
  EXPECT_EQ(message(json{{"kind", "linear"}, {"values", {1, 0}}, {"span", 0}}),
            "/p/eps: span must be a positive number");
  EXPECT_EQ(message(json{{"kind", "exponential"}, {"values", {1, 0}}, {"span", -3}}),
            "/p/eps: span must be a positive number");
  EXPECT_EQ(message(json{{"kind", "steps"}}).rfind("/p/eps/kind: unknown kind 'steps'", 0), 0u);
  EXPECT_EQ(message(json{{"kind", "linear"}, {"values", {1, 0}}, {"span", 5}, {"x", 1}}),
            "/p/eps/x: unknown key (expected kind, values, span or points)");
  EXPECT_EQ(message(json{{"kind", "piecewise"}, {"points", {{0, 1}, {1}}}}),
            "/p/eps/points/1: expected [position, value]");
  EXPECT_EQ(message(json("fast")), "/p/eps: expected a number or a schedule object, found string");
}

}  // namespace
}  // namespace mf
