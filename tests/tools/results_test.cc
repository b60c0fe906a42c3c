// The result files (tools/report/results.h) against hand-computed statistics.
#include "tools/report/results.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mf::report {
namespace {

using nlohmann::ordered_json;

// A run whose evaluation episodes have raw_return = `returns` and landmarks_covered = 1/3 each.
RunRecord run(uint64_t seed, const std::vector<double>& returns, double env_steps, double train_s,
              int agents = 3, int cycles = 75) {
  RunRecord r;
  r.dir = "/runs/x/s" + std::to_string(seed);
  r.seed = seed;
  r.summary = {
      {"env_steps", env_steps}, {"train_s", train_s}, {"env_steps_per_s", env_steps / train_s}};
  r.pipeline = {
      {"resources", {{"env", {{"params", {{"agents", agents}, {"max_cycles", cycles}}}}}}}};
  for (double v : returns) {
    metrics::EpisodeMetrics e;
    e.raw_return = v;
    e.landmarks_covered = 1.0 / 3.0;
    r.eval.push_back(e);
  }
  return r;
}

std::vector<LabelRuns> two_labels() {
  LabelRuns a{
      "A", "pipe-a", false, {run(1, {-10, -20, -30, -40}, 1000, 2), run(2, {-20, -40}, 1000, 4)}};
  LabelRuns ref{"random", "pipe-r", true, {run(1, {-90, -100}, 500, 1)}};
  return {a, ref};
}

TEST(Results, JsonHoldsHandComputedStatistics) {
  const ordered_json r = results_json("exp", two_labels());
  EXPECT_EQ(r["format"], "marlflow-results");
  ASSERT_EQ(r["labels"].size(), 2u);
  const ordered_json& a = r["labels"][0];
  EXPECT_EQ(a["label"], "A");
  EXPECT_EQ(a["seeds"], ordered_json::array({1, 2}));
  const ordered_json& ret = a["metrics"]["raw_return"];
  // Episodes -10 -20 -30 -40 -20 -40: mean -160/6; sample std by hand.
  const double mean = -160.0 / 6.0;
  double ss = 0;
  for (double v : {-10.0, -20.0, -30.0, -40.0, -20.0, -40.0}) ss += (v - mean) * (v - mean);
  EXPECT_NEAR(ret["mean"].get<double>(), mean, 1e-12);
  EXPECT_NEAR(ret["std"].get<double>(), std::sqrt(ss / 5.0), 1e-12);
  EXPECT_EQ(ret["n"], 6);
  EXPECT_EQ(ret["seeds"], 2);
  // Seed means -25 and -30: their mean -27.5, sd 5 / sqrt(2), CI half width t(0.975, 1) * 2.5.
  EXPECT_DOUBLE_EQ(ret["seed_mean"].get<double>(), -27.5);
  EXPECT_NEAR(ret["seed_std"].get<double>(), 5.0 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(ret["ci95_low"].get<double>(), -27.5 - 12.7062047 * 2.5, 1e-5);
  EXPECT_NEAR(ret["ci95_high"].get<double>(), -27.5 + 12.7062047 * 2.5, 1e-5);
  // IQM of the six sorted (-40 -40 -30 -20 -20 -10): cut one each side -> mean(-40 -30 -20 -20).
  EXPECT_DOUBLE_EQ(ret["iqm"].get<double>(), -27.5);
  EXPECT_LE(ret["iqm_ci95_low"].get<double>(), ret["iqm"].get<double>());
  EXPECT_GE(ret["iqm_ci95_high"].get<double>(), ret["iqm"].get<double>());
  // Per-run figures: one value per seed.
  const ordered_json& steps = a["metrics"]["train_s"];
  EXPECT_DOUBLE_EQ(steps["mean"].get<double>(), 3.0);
  EXPECT_EQ(steps["n"], 2);
  // One seed: no CI (null), but a mean.
  const ordered_json& ref = r["labels"][1]["metrics"]["raw_return"];
  EXPECT_TRUE(ref["ci95_low"].is_null());
  EXPECT_DOUBLE_EQ(ref["mean"].get<double>(), -95.0);
  EXPECT_TRUE(r["labels"][1]["reference"].get<bool>());
}

TEST(Results, CsvHasOneRowPerLabelAndMetricAndEmptyCellsForNull) {
  const ordered_json r = results_json("exp", two_labels());
  const std::string csv = results_csv(r);
  size_t lines = 0;
  for (char c : csv) lines += c == '\n';
  const size_t per_label = metrics::kMetricCount + run_figure_names().size();
  EXPECT_EQ(lines, 1 + 2 * per_label);
  EXPECT_EQ(csv.rfind("label,pipeline,reference,metric,mean,std,n,seeds,seed_mean", 0), 0u);
  EXPECT_NE(csv.find("\nA,pipe-a,false,raw_return,-26.666666666666668,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("\nrandom,pipe-r,true,raw_return,-95,7.0710678118654755,2,1,-95,,,,"),
            std::string::npos)
      << csv;
}

TEST(Results, MarkdownHasTheReportColumnsPerLabel) {
  const std::string md = results_markdown(results_json("exp", two_labels()), 2);
  EXPECT_NE(md.find("| shaped return | min landmark distance | landmarks covered |"),
            std::string::npos);
  EXPECT_NE(md.find("| A | 2 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| random (reference) | 1 |"), std::string::npos);
  EXPECT_NE(md.find("−26.67 ± "), std::string::npos);  // raw return, real minus
  EXPECT_NE(md.find("| A | raw_return | 2 | −27.50 | [−59.27, 4.27] |"), std::string::npos) << md;
  EXPECT_NE(md.find("| random | raw_return | 1 | −95.00 | [—, —] |"), std::string::npos);
}

TEST(Results, MarlEvalExportHasThatToolsLayout) {
  const ordered_json m = marl_eval_json(two_labels());
  ASSERT_TRUE(m.contains("MPE"));
  ASSERT_TRUE(m["MPE"].contains("simple_spread_v3_t75"));  // 75 steps: not PettingZoo's 25
  const ordered_json& algos = m["MPE"]["simple_spread_v3_t75"];
  EXPECT_FALSE(algos.contains("random"));  // references are not algorithms
  ASSERT_TRUE(algos.contains("A"));
  ASSERT_TRUE(algos["A"].contains("run_1"));
  ASSERT_TRUE(algos["A"].contains("run_2"));
  const ordered_json& step = algos["A"]["run_2"]["step_0"];
  EXPECT_EQ(step["step_count"], 1000);
  EXPECT_EQ(step["return"], ordered_json::array({-20.0, -40.0}));
  EXPECT_EQ(algos["A"]["run_2"]["absolute_metrics"]["return"], step["return"]);
  EXPECT_EQ(step["landmarks_covered"].size(), 2u);
  LabelRuns n6{"B", "p", false, {run(1, {-1}, 10, 1, 6, 25)}};
  EXPECT_TRUE(marl_eval_json({n6})["MPE"].contains("simple_spread_v3_n6"));
}

}  // namespace
}  // namespace mf::report
