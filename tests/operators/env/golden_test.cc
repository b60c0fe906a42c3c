#include "operators/env/golden.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "operators/env/simple_spread.h"

namespace mf::env {
namespace {

namespace fs = std::filesystem;

fs::path golden_dir() {
  return fs::path(MF_SOURCE_DIR) / ".." / "shared" / "golden" / "simple_spread_v3";
}

std::vector<std::string> golden_files() {
  std::vector<std::string> out;
  for (const auto& entry : fs::directory_iterator(golden_dir()))
    if (entry.path().extension() == ".json") out.push_back(entry.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<GoldenCase> load_all() {
  std::vector<GoldenCase> cases;
  for (const std::string& f : golden_files()) {
    GoldenCase c;
    const std::string err = load_golden(f, &c);
    EXPECT_EQ(err, "") << f;
    cases.push_back(std::move(c));
  }
  return cases;
}

void expect_exact(const ReplayResult& r) {
  EXPECT_TRUE(r.pass) << r.case_id << ": " << r.failure;
  // Bit-exact build: every deviation is zero (the tolerances are only the contract).
  EXPECT_EQ(r.dev.agent_pos, 0.0) << r.case_id;
  EXPECT_EQ(r.dev.agent_vel, 0.0) << r.case_id;
  EXPECT_EQ(r.dev.rewards, 0.0) << r.case_id;
  EXPECT_EQ(r.dev.global_reward, 0.0) << r.case_id;
  EXPECT_EQ(r.dev.local_reward, 0.0) << r.case_id;
  EXPECT_EQ(r.dev.obs_f64, 0.0) << r.case_id;
  EXPECT_EQ(r.dev.obs_abs, 0.0) << r.case_id;
  EXPECT_EQ(r.dev.colliding_pairs_mismatches, 0) << r.case_id;
  EXPECT_EQ(r.dev.truncation_mismatches, 0) << r.case_id;
  EXPECT_TRUE(r.refused_after_end) << r.case_id;
}

TEST(Golden, AllNineCasesArePresent) {
  EXPECT_EQ(golden_files().size(), 9u);
}

TEST(Golden, EveryCaseReplaysBitExactOneEnvAtATime) {
  for (const GoldenCase& c : load_all()) {
    const ReplayResult r = replay(c);
    EXPECT_EQ(r.batch_size, 1);
    EXPECT_EQ(r.steps, c.max_cycles);
    expect_exact(r);
  }
}

TEST(Golden, EveryCaseReplaysBitExactInMixedBatches) {
  const std::vector<GoldenCase> cases = load_all();
  std::vector<const GoldenCase*> ptrs;
  for (const GoldenCase& c : cases) ptrs.push_back(&c);
  // Reverse order too, so a case's row index in the batch changes.
  for (int pass = 0; pass < 2; ++pass) {
    const std::vector<ReplayResult> rs = replay_batch(ptrs);
    ASSERT_EQ(rs.size(), cases.size());
    int largest_batch = 0;
    for (size_t i = 0; i < rs.size(); ++i) {
      EXPECT_EQ(rs[i].case_id, ptrs[i]->case_id);
      largest_batch = std::max(largest_batch, rs[i].batch_size);
      expect_exact(rs[i]);
    }
    // The six discrete N=3, 25-step cases (local_ratio 0, 0.5 and 1) share one SimpleSpread.
    EXPECT_EQ(largest_batch, 6);
    std::reverse(ptrs.begin(), ptrs.end());
  }
}

TEST(Golden, ReplicatedCaseInLargeBatchStaysExact) {
  // 40 copies of the contact-heavy N=5 case: rows of several kernel chunks.
  GoldenCase c;
  ASSERT_EQ(load_golden((golden_dir() / "n5_lr0.5_mc25_seed4_mixed.json").string(), &c), "");
  std::vector<const GoldenCase*> ptrs(40, &c);
  for (const ReplayResult& r : replay_batch(ptrs)) {
    EXPECT_EQ(r.batch_size, 40);
    expect_exact(r);
  }
}

TEST(Golden, ResetPettingZooReproducesEveryInitialState) {
  for (const GoldenCase& c : load_all()) {
    SpreadConfig cfg;
    cfg.agents = c.agents;
    SimpleSpread env(cfg);
    env.reset_pettingzoo(0, c.reset_seed);
    std::vector<double> pos(2 * c.agents), vel(2 * c.agents), lm(2 * c.agents);
    env.get_state(0, pos.data(), vel.data(), lm.data());
    EXPECT_EQ(pos, c.agent_pos) << c.case_id;
    EXPECT_EQ(vel, c.agent_vel) << c.case_id;
    EXPECT_EQ(lm, c.landmark_pos) << c.case_id;
  }
}

TEST(Golden, PerturbedCaseFailsAndNamesTheField) {
  GoldenCase c;
  ASSERT_EQ(load_golden((golden_dir() / "n3_lr0.5_mc25_seed1_uniform.json").string(), &c), "");
  c.steps[4].agent_vel[3] += 1e-8;
  ReplayResult r = replay(c);
  EXPECT_FALSE(r.pass);
  EXPECT_EQ(r.failure, "agent_vel at step 5");
  EXPECT_NEAR(r.dev.agent_vel, 1e-8, 1e-12);

  ASSERT_EQ(load_golden((golden_dir() / "n3_lr0.5_mc25_seed1_uniform.json").string(), &c), "");
  c.steps[2].colliding_pairs += 1;
  r = replay(c);
  EXPECT_FALSE(r.pass);
  EXPECT_EQ(r.dev.colliding_pairs_mismatches, 1);
  EXPECT_EQ(r.failure, "colliding_pairs at step 3");
}

TEST(Golden, ReportsAreJsonAndText) {
  GoldenCase c;
  ASSERT_EQ(load_golden((golden_dir() / "n3_lr0.5_mc25_seed0_uniform.json").string(), &c), "");
  const std::vector<ReplayResult> rs = {replay(c)};
  const std::string j = golden_report_json(rs);
  EXPECT_NE(j.find("\"pass\":true"), std::string::npos) << j;
  EXPECT_NE(j.find("\"case_id\":\"n3_lr0.5_mc25_seed0_uniform\""), std::string::npos) << j;
  const std::string t = golden_report_text(rs);
  EXPECT_NE(t.find("PASS n3_lr0.5_mc25_seed0_uniform"), std::string::npos) << t;
  EXPECT_NE(t.find("1/1 golden cases pass"), std::string::npos) << t;
}

TEST(Golden, RunEnvCheckExitCodes) {
  std::ostringstream out, err;
  EXPECT_EQ(run_env_check(golden_files(), true, true, out, err), 0) << err.str();
  EXPECT_NE(out.str().find("\"check\":\"env\""), std::string::npos);
  std::ostringstream out2, err2;
  // 1, as for any problem (docs/cli.md); it was 2 (issue 13 row 16).
  EXPECT_EQ(run_env_check({"/nonexistent/case.json"}, false, false, out2, err2), 1);
  EXPECT_NE(err2.str().find("/nonexistent/case.json: cannot open file"), std::string::npos);
}

// Malformed files: each message names the file and the JSON pointer of the problem.
class GoldenMalformed : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("mf_env_golden_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    std::ifstream in(golden_dir() / "n3_lr0.5_mc25_seed0_uniform.json");
    std::ostringstream ss;
    ss << in.rdbuf();
    text_ = ss.str();
    path_ = (dir_ / "bad.json").string();
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Replaces the first occurrence of `from` in the good file by `to`, writes, loads.
  std::string load_edited(const std::string& from, const std::string& to) {
    std::string t = text_;
    const size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) t = t.substr(0, at) + to + t.substr(at + from.size());
    return load_text(t);
  }
  std::string load_text(const std::string& t) {
    std::ofstream(path_) << t;
    GoldenCase c;
    return load_golden(path_, &c);
  }
  fs::path dir_;
  std::string text_, path_;
};

TEST_F(GoldenMalformed, GoodFileLoads) {
  EXPECT_EQ(load_text(text_), "");
}

TEST_F(GoldenMalformed, InvalidJson) {
  const std::string e = load_text("{\"format\": ");
  EXPECT_EQ(e.rfind(path_ + ": invalid JSON", 0), 0u) << e;
}

// Issue 13 row 1: a number outside double's range aborted the reader (uncaught out_of_range).
TEST_F(GoldenMalformed, NumberOutOfDoubleRange) {
  const std::string e = load_edited("\"max_cycles\": 25", "\"max_cycles\": 1e309");
  EXPECT_EQ(e.rfind(path_ + ": invalid JSON: number overflow parsing '1e309'", 0), 0u) << e;
}

TEST_F(GoldenMalformed, WrongFormat) {
  EXPECT_EQ(load_edited("simple_spread_v3-golden/1", "simple_spread_v3-golden/9"),
            path_ +
                ": /format: expected \"simple_spread_v3-golden/1\", got "
                "\"simple_spread_v3-golden/9\"");
}

TEST_F(GoldenMalformed, MissingField) {
  EXPECT_EQ(load_edited("\"global_reward\"", "\"global_rewardX\""),
            path_ + ": /steps/0/global_reward: missing field");
  EXPECT_EQ(load_edited("\"config\"", "\"configX\""), path_ + ": /config: missing field");
}

TEST_F(GoldenMalformed, WrongLength) {
  // Drop the last element of the first agent's initial position.
  const std::string e = load_edited("\"pos\": [", "\"pos\": [0.5], \"unused\": [");
  EXPECT_EQ(e,
            path_ + ": /initial_state/agents/0/pos: expected an array of length 2, got length 1");
}

TEST_F(GoldenMalformed, WrongType) {
  EXPECT_EQ(load_edited("\"colliding_pairs\": 0", "\"colliding_pairs\": \"none\""),
            path_ + ": /steps/0/colliding_pairs: expected an integer, got string");
}

TEST_F(GoldenMalformed, ActionOutOfRange) {
  // The top-level "actions" comes before "steps"; edit the first step's first action.
  const size_t steps = text_.find("\"steps\"");
  ASSERT_NE(steps, std::string::npos);
  const std::string key = "\"actions\": [";
  const size_t v = text_.find(key, steps) + key.size();
  const size_t comma = text_.find(',', v);
  EXPECT_EQ(load_text(text_.substr(0, v) + "7" + text_.substr(comma)),
            path_ + ": /steps/0/actions/0: discrete action 7 outside 0..4");
}

TEST_F(GoldenMalformed, StepCountMustMatchMaxCycles) {
  EXPECT_EQ(load_edited("\"max_cycles\": 25", "\"max_cycles\": 26"),
            path_ + ": /steps: expected an array of length 26, got length 25");
}

}  // namespace
}  // namespace mf::env
