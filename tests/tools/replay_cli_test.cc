// `marlflow replay RUN_DIR` as the real binary on a short GACRL smoke run in a temporary
// directory: without a record it records one (marlflow eval --record 3) and writes replay.html
// holding the record's frames with edges and symbols; --out and --episodes; refusals (no
// pipeline.json, a missing tagged record) exit 1 naming the path.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/tools/cli_process.h"
#include "tests/tools/report_fixture.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

using Outcome = mf::testing::CliOutcome;
const auto& read_all = mf::testing::read_file;

class ReplayCli : public ::testing::Test {
 protected:
  // One trained run for every test of the suite (3 schedule episodes: a fraction of a second).
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("mf_replay_cli_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    run_ = root_ / "gacrl-run";
    const Outcome t = marlflow({"train", std::string(MF_SOURCE_DIR) + "/pipelines/gacrl_smoke.json",
                                "--set", "schedule.episodes=3", "--out", run_.string(), "--quiet"});
    train_code_ = t.code;
    train_err_ = t.err;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  void SetUp() override { ASSERT_EQ(train_code_, 0) << train_err_; }

  static Outcome marlflow(const std::vector<std::string>& args) {
    static int runs = 0;
    return mf::testing::run_marlflow(args, root_ / ("cmd_" + std::to_string(runs++)));
  }

  static fs::path root_, run_;
  static int train_code_;
  static std::string train_err_;
};

fs::path ReplayCli::root_, ReplayCli::run_;
int ReplayCli::train_code_ = -1;
std::string ReplayCli::train_err_;

TEST_F(ReplayCli, RecordsWhenMissingAndWritesThePlayerWithEdgesAndSymbols) {
  ASSERT_FALSE(fs::exists(run_ / "eval-record.json"));
  const Outcome r = marlflow({"replay", run_.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, (run_ / "replay.html").string() + "\n");
  EXPECT_NE(r.err.find("--record 3"), std::string::npos) << r.err;
  ASSERT_TRUE(fs::exists(run_ / "eval-record.json"));
  const ordered_json record = ordered_json::parse(read_all(run_ / "eval-record.json"));
  ASSERT_EQ(record["episodes"].size(), 3u);
  const std::string html = read_all(run_ / "replay.html");
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("<title>marlflow replay: gacrl-smoke, seed "), std::string::npos)
      << html.substr(0, 400);
  EXPECT_NE(html.find("class=\"mf-player\""), std::string::npos);
  EXPECT_NE(html.find(std::string(mf::report::asset("player.js"))), std::string::npos);
  const ordered_json embedded =
      ordered_json::parse(mf::testing::script_text(html, "mf-replay-data-0"));
  EXPECT_EQ(embedded, record);
  // GACRL: every frame has the agents, edges and symbols; a whole episode of frames.
  const ordered_json& frames = embedded["episodes"][0]["frames"];
  ASSERT_EQ(frames.size(), embedded["episode_length"].get<size_t>());
  ASSERT_GT(frames.size(), 1u);
  for (const auto& f : frames) {
    EXPECT_EQ(f["agents"].size(), 3u);
    ASSERT_TRUE(f.contains("edges"));
    ASSERT_TRUE(f.contains("symbols"));
    EXPECT_EQ(f["symbols"].size(), 3u);
  }
  EXPECT_TRUE(mf::testing::external_urls(html).empty());

  // Again: the record is there now, so nothing is recorded; --out and --episodes 1.
  const fs::path other = root_ / "one.html";
  const Outcome again =
      marlflow({"replay", run_.string(), "--out", other.string(), "--episodes", "1"});
  ASSERT_EQ(again.code, 0) << again.err;
  EXPECT_EQ(again.out, other.string() + "\n");
  EXPECT_EQ(again.err.find("--record"), std::string::npos) << again.err;
  const ordered_json one =
      ordered_json::parse(mf::testing::script_text(read_all(other), "mf-replay-data-0"));
  ASSERT_EQ(one["episodes"].size(), 1u);
  EXPECT_EQ(one["episodes"][0], record["episodes"][0]);
}

TEST_F(ReplayCli, RunDirectoryWithoutPipelineJsonIsRefusedNamingIt) {
  const fs::path empty = root_ / "not-a-run";
  fs::create_directories(empty);
  const Outcome r = marlflow({"replay", empty.string()});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(empty.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("pipeline.json"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(empty / "replay.html"));

  const Outcome missing = marlflow({"replay", (root_ / "no-such-dir").string()});
  EXPECT_EQ(missing.code, 1);
  EXPECT_NE(missing.err.find((root_ / "no-such-dir").string()), std::string::npos) << missing.err;
}

TEST_F(ReplayCli, MissingTaggedRecordIsRefusedNamingTheFile) {
  const Outcome r = marlflow({"replay", run_.string(), "--tag", "n6"});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find((run_ / "eval-n6-record.json").string()), std::string::npos) << r.err;
  const Outcome bad = marlflow({"replay", run_.string(), "--tag", "../x"});
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("--tag"), std::string::npos) << bad.err;
}

TEST_F(ReplayCli, MalformedRecordIsRefusedNamingTheFile) {
  const fs::path copy = root_ / "malformed";
  fs::copy(run_, copy, fs::copy_options::recursive);
  std::ofstream(copy / "eval-bad-record.json") << "{\"episodes\": ";
  const Outcome r = marlflow({"replay", copy.string(), "--tag", "bad"});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find((copy / "eval-bad-record.json").string()), std::string::npos) << r.err;
}

}  // namespace
