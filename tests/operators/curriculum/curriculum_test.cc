#include "operators/curriculum/curriculum.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mf::curriculum {
namespace {

Curriculum parse_ok(std::string_view text) {
  CurriculumParse p = Curriculum::from_json_text(text);
  EXPECT_TRUE(p.ok()) << p.error;
  return p.ok() ? *p.value : Curriculum{};
}

std::string parse_error(std::string_view text) {
  CurriculumParse p = Curriculum::from_json_text(text);
  EXPECT_FALSE(p.ok());
  EXPECT_FALSE(p.value.has_value());
  return p.error;
}

constexpr std::string_view kReport =
    R"({"kind":"linear","episodes":1500,"local_ratio":[1.0,0.5],"coverage_threshold":[0.5,0.15]})";

TEST(CurriculumJson, ParsesTheReportCurriculum) {
  Curriculum c = parse_ok(kReport);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_DOUBLE_EQ(c.value_at("local_ratio", 0), 1.0);
  EXPECT_DOUBLE_EQ(c.value_at("local_ratio", 750), 0.75);
  EXPECT_DOUBLE_EQ(c.value_at("local_ratio", 1500), 0.5);
  EXPECT_DOUBLE_EQ(c.value_at("coverage_threshold", 0), 0.5);
  EXPECT_DOUBLE_EQ(c.value_at("coverage_threshold", 3000), 0.15);
  const std::vector<double> v = c.values_at(300);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_DOUBLE_EQ(v[*c.index_of("local_ratio")], 0.9);
  EXPECT_DOUBLE_EQ(v[*c.index_of("coverage_threshold")], 0.5 - 0.35 * 0.2);
}

TEST(CurriculumJson, KindDefaultsToLinearAndCanBeGivenByTheResourceType) {
  Curriculum lin = parse_ok(R"({"episodes":100,"local_ratio":[1.0,0.5]})");
  EXPECT_EQ(lin.schedules()[0].kind, ScheduleKind::kLinear);
  CurriculumParse ex = Curriculum::from_json_text(R"({"episodes":100,"local_ratio":[1.0,0.5]})",
                                                  ScheduleKind::kExponential);
  ASSERT_TRUE(ex.ok()) << ex.error;
  EXPECT_EQ(ex.value->schedules()[0].kind, ScheduleKind::kExponential);
  EXPECT_DOUBLE_EQ(ex.value->schedules()[0].span, 20.0);  // episodes / 5
}

TEST(CurriculumJson, DecayEpisodesShortensTheRamp) {
  Curriculum c = parse_ok(R"({"episodes":1500,"decay_episodes":500,"local_ratio":[1.0,0.5]})");
  EXPECT_DOUBLE_EQ(c.value_at("local_ratio", 250), 0.75);
  EXPECT_DOUBLE_EQ(c.value_at("local_ratio", 500), 0.5);
  EXPECT_DOUBLE_EQ(c.value_at("local_ratio", 1499), 0.5);
}

TEST(CurriculumJson, AcceptsPerValueKindsAndConstants) {
  Curriculum c = parse_ok(
      R"({"episodes":1000,
          "local_ratio":{"kind":"exponential","values":[1.0,0.5],"time_constant":200},
          "coverage_threshold":[0.5,0.15],
          "entropy":0.01})");
  EXPECT_NEAR(c.value_at("local_ratio", 200), 0.5 + 0.5 * std::exp(-1.0), 1e-15);
  EXPECT_DOUBLE_EQ(c.value_at("coverage_threshold", 500), 0.325);
  EXPECT_DOUBLE_EQ(c.value_at("entropy", 999), 0.01);
  EXPECT_EQ(c.schedules()[*c.index_of("entropy")].kind, ScheduleKind::kConstant);
}

TEST(CurriculumJson, FinalValuesAreTheEndValues) {
  Curriculum c = parse_ok(
      R"({"episodes":1000,"local_ratio":{"kind":"exponential","values":[1.0,0.5]},
          "coverage_threshold":[0.5,0.15]})");
  EXPECT_DOUBLE_EQ(c.final_value("local_ratio"), 0.5);
  EXPECT_DOUBLE_EQ(c.final_value("coverage_threshold"), 0.15);
  const std::vector<double> f = c.final_values();
  EXPECT_DOUBLE_EQ(f[*c.index_of("local_ratio")], 0.5);
}

TEST(CurriculumJson, ToJsonParsesBackToTheSameValues) {
  Curriculum a = parse_ok(
      R"({"episodes":900,"local_ratio":{"kind":"exponential","values":[1.0,0.5]},
          "coverage_threshold":[0.5,0.15],"w":2.5})");
  Curriculum b = parse_ok(a.to_json().dump());
  ASSERT_EQ(a.names(), b.names());
  for (int64_t e : {0, 1, 77, 450, 900, 5000}) EXPECT_EQ(a.values_at(e), b.values_at(e));
}

struct BadCase {
  const char* json;
  const char* message;
};

TEST(CurriculumJson, ValidationMessagesNameTheField) {
  const BadCase cases[] = {
      {R"([1, 2])", "/: expected an object, got array"},
      {R"({"kind":"cosine","episodes":10,"local_ratio":[1,0.5]})",
       "/kind: unknown schedule kind \"cosine\" (expected \"linear\", \"exponential\" or "
       "\"constant\")"},
      {R"({"kind":3,"episodes":10,"local_ratio":[1,0.5]})",
       "/kind: expected a string (\"linear\", \"exponential\" or \"constant\"), got number"},
      {R"({"episodes":-3,"local_ratio":[1,0.5]})",
       "/episodes: expected a positive integer, got -3"},
      {R"({"episodes":10.5,"local_ratio":[1,0.5]})",
       "/episodes: expected a positive integer, got number 10.5"},
      {R"({"episodes":"many","local_ratio":[1,0.5]})",
       "/episodes: expected a positive integer, got string"},
      {R"({"episodes":10,"decay_episodes":0,"local_ratio":[1,0.5]})",
       "/decay_episodes: expected a positive number, got 0"},
      {R"({"local_ratio":[1,0.5]})",
       "/local_ratio: a linear schedule needs \"episodes\" or \"decay_episodes\""},
      {R"({"kind":"exponential","local_ratio":[1,0.5]})",
       "/local_ratio: an exponential schedule needs \"time_constant\" or \"episodes\""},
      {R"({"episodes":10,"local_ratio":[1,0.5,0.2]})",
       "/local_ratio: expected [start, end] (two numbers), got an array of 3 values"},
      {R"({"episodes":10,"local_ratio":[1,"half"]})",
       "/local_ratio/1: expected a number, got string"},
      {R"({"episodes":10,"local_ratio":[1.5,0.5]})",
       "/local_ratio/0: local_ratio must lie in [0, 1], got 1.5"},
      {R"({"episodes":10,"coverage_threshold":[0.5,0]})",
       "/coverage_threshold/1: coverage_threshold must be positive, got 0.0"},
      {R"({"episodes":10,"coverage_threshold":{"values":[0.5,-1]}})",
       "/coverage_threshold/values/1: coverage_threshold must be positive, got -1.0"},
      {R"({"episodes":10,"local_ratio":"1 to 0.5"})",
       "/local_ratio: expected a schedule ([start, end], a number, or an object with \"values\"), "
       "got string"},
      {R"({"episodes":10,"local_ratio":{"kind":"linear","valuez":[1,0.5]}})",
       "/local_ratio/valuez: unknown key (expected \"kind\", \"values\", \"decay_episodes\" or "
       "\"time_constant\")"},
      {R"({"episodes":10,"local_ratio":{"kind":"linear"}})",
       "/local_ratio: missing \"values\": [start, end]"},
      {R"({"episodes":10,"local_ratio":{"kind":"exponential","values":[1,0.5],"time_constant":-2}})",
       "/local_ratio/time_constant: expected a positive number, got -2"},
      {R"({"episodes":10,"local_ratio":{"kind":"constant","values":[1,0.5]}})",
       "/local_ratio: a constant schedule needs equal start and end values, got [1.0, 0.5]"},
      {R"({"episodes":10})", "/: no schedules given (e.g. \"local_ratio\": [1.0, 0.5])"},
      {R"({"episodes":10,)", "/: not valid JSON"},
  };
  for (const BadCase& c : cases) EXPECT_EQ(parse_error(c.json), c.message) << c.json;
}

TEST(CurriculumRequire, NamesTheMissingSchedule) {
  Curriculum c = parse_ok(R"({"episodes":10,"local_ratio":[1,0.5]})");
  EXPECT_EQ(c.require({"local_ratio"}), "");
  EXPECT_EQ(c.require({"local_ratio", "coverage_threshold"}),
            "/coverage_threshold: missing schedule \"coverage_threshold\"");
}

TEST(CurriculumAdd, ValidatesAndReplaces) {
  Curriculum c;
  EXPECT_EQ(c.add("local_ratio", Schedule::linear(1.0, 0.5, 0)),
            "/local_ratio: decay_episodes must be a positive number");
  EXPECT_EQ(c.add("local_ratio", Schedule::linear(1.0, -0.5, 10)),
            "/local_ratio/values/1: local_ratio must lie in [0, 1], got -0.5");
  EXPECT_EQ(c.size(), 0u);
  EXPECT_EQ(c.add("local_ratio", Schedule::linear(1.0, 0.5, 10)), "");
  EXPECT_EQ(c.add("local_ratio", Schedule::constant(0.25)), "");
  EXPECT_EQ(c.size(), 1u);
  EXPECT_EQ(c.value_at("local_ratio", 3), 0.25);
}

// mf::Schedule's one `span` is reported under the curriculum's key for each kind.
TEST(CurriculumAdd, NamesTheSpanByTheCurriculumKey) {
  Curriculum c;
  EXPECT_EQ(c.add("local_ratio", Schedule::exponential(1.0, 0.5, 0)),
            "/local_ratio: time_constant must be a positive number");
  EXPECT_EQ(c.add("local_ratio", Schedule::linear(1.0, 0.5, -1)),
            "/local_ratio: decay_episodes must be a positive number");
}

// The curriculum's JSON knows linear, exponential and constant only, so it refuses the other
// kinds of mf::Schedule rather than hold a schedule to_json() could not write back.
TEST(CurriculumAdd, RefusesKindsWithoutACurriculumForm) {
  Curriculum c;
  EXPECT_EQ(c.add("local_ratio", Schedule::cosine(1.0, 0.5, 10)),
            "/local_ratio: a curriculum schedule is linear, exponential or constant, got cosine");
  EXPECT_EQ(c.add("local_ratio", Schedule::piecewise({{0.0, 1.0}, {10.0, 0.5}})),
            "/local_ratio: a curriculum schedule is linear, exponential or constant, got "
            "piecewise");
  EXPECT_EQ(c.size(), 0u);
  CurriculumParse p =
      Curriculum::from_json_text(R"({"episodes":10,"local_ratio":[1,0.5]})", ScheduleKind::kCosine);
  EXPECT_EQ(p.error,
            "/local_ratio: a curriculum schedule is linear, exponential or constant, got cosine");
}

TEST(CurriculumState, AdvancesAndRoundTripsThroughSaveLoad) {
  Curriculum c = parse_ok(kReport);
  EXPECT_EQ(c.episode(), 0);
  c.advance();
  c.advance(299);
  EXPECT_EQ(c.episode(), 300);
  EXPECT_DOUBLE_EQ(c.current_value("local_ratio"), 0.9);
  const nlohmann::json saved = c.save_state();

  Curriculum d = parse_ok(kReport);
  EXPECT_EQ(d.load_state(saved), "");
  EXPECT_EQ(d.episode(), 300);
  EXPECT_EQ(d.current_values(), c.current_values());
}

TEST(CurriculumState, LoadRefusesMismatchedOrMalformedState) {
  Curriculum c = parse_ok(kReport);
  c.set_episode(7);
  Curriculum other = parse_ok(R"({"episodes":10,"local_ratio":[1,0.5]})");
  EXPECT_EQ(other.load_state(c.save_state()),
            "/schedules: saved schedules [\"coverage_threshold\",\"local_ratio\"] do not match "
            "this curriculum's [\"local_ratio\"]");
  EXPECT_EQ(other.episode(), 0);
  EXPECT_EQ(other.load_state(nlohmann::json{{"episode", -1}, {"schedules", {"local_ratio"}}}),
            "/episode: expected a non-negative integer, got -1");
  EXPECT_EQ(other.load_state(nlohmann::json{{"schedules", {"local_ratio"}}}),
            "/: missing \"episode\"");
  EXPECT_EQ(other.load_state(nlohmann::json{{"episode", 3}, {"schedules", {"local_ratio"}}}), "");
  EXPECT_EQ(other.episode(), 3);
}

}  // namespace
}  // namespace mf::curriculum
