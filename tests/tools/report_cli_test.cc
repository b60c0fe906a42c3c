// `marlflow report` as the real binary on MAPPO smoke runs in a temporary directory (issue 13,
// row 12): runs of one pipeline trained with other --set overrides are not pooled as seeds
// unless labelled; eval.csv is checked against the evaluation it was written with (summary.json
// or eval.json), so a file cut at a row boundary, a non-finite cell in any column or a changed
// cell is refused naming the file (and row). --by-spacing splits each group's episodes by the
// distance between their two closest landmarks, read from the replay of every episode.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/tools/cli_process.h"

namespace {

namespace fs = std::filesystem;

using Outcome = mf::testing::CliOutcome;
const auto& read_all = mf::testing::read_file;

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

class ReportCli : public ::testing::Test {
 protected:
  // Three finished runs shared by the suite: seeds 1 and 2 of mappo_smoke as shipped, seed 3
  // with another actor learning rate.
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("mf_report_cli_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    const std::string p = std::string(MF_SOURCE_DIR) + "/pipelines/mappo_smoke.json";
    const std::vector<std::vector<std::string>> runs = {
        {"--seed", "1", "--out", run("s1")},
        {"--seed", "2", "--out", run("s2")},
        {"--seed", "3", "--set", "resources.actor.params.lr=0.01", "--out", run("lr")}};
    for (const auto& r : runs) {
      std::vector<std::string> args = {"train", p, "--quiet"};
      args.insert(args.end(), r.begin(), r.end());
      const Outcome t = marlflow(args);
      if (t.code != 0) {
        train_err_ = t.err;
        return;
      }
    }
    trained_ = true;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  void SetUp() override { ASSERT_TRUE(trained_) << train_err_; }

  static std::string run(const std::string& name) { return (root_ / name).string(); }
  static Outcome marlflow(const std::vector<std::string>& args) {
    static int n = 0;
    return mf::testing::run_marlflow(args, root_ / ("cmd_" + std::to_string(n++)));
  }
  // A copy of run `from` as `name`, with eval.csv replaced by `csv`.
  static std::string with_eval_csv(const std::string& from, const std::string& name,
                                   const std::string& csv) {
    const std::string to = run(name);
    fs::remove_all(to);
    fs::copy(run(from), to, fs::copy_options::recursive);
    std::ofstream(fs::path(to) / "eval.csv", std::ios::binary | std::ios::trunc) << csv;
    return to;
  }
  static std::vector<std::string> lines(const std::string& text) {
    std::vector<std::string> v;
    std::stringstream ss(text);
    for (std::string l; std::getline(ss, l);) v.push_back(l);
    return v;
  }
  static std::string join(const std::vector<std::string>& v, size_t n) {
    std::string s;
    for (size_t i = 0; i < n && i < v.size(); ++i) s += v[i] + "\n";
    return s;
  }

  static fs::path root_;
  static bool trained_;
  static std::string train_err_;
};

fs::path ReportCli::root_;
bool ReportCli::trained_ = false;
std::string ReportCli::train_err_;

TEST_F(ReportCli, PoolsSeedsOfOneSetting) {
  const Outcome r = marlflow({"report", run("s1"), run("s2")});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "| mappo-smoke | raw_return | ")) << r.out;
  EXPECT_TRUE(contains(r.out, " | 200 | 2 | ")) << r.out;  // episodes, seeds
}

TEST_F(ReportCli, RefusesToPoolRunsWithOtherOverridesNamingBothAndTheDifference) {
  const Outcome r = marlflow({"report", run("s1"), run("s2"), run("lr")});
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.err, run("lr") + ": its setting")) << r.err;
  EXPECT_TRUE(contains(r.err, "differs from that of " + run("s1"))) << r.err;
  EXPECT_TRUE(contains(r.err, "/pipeline/resources/actor/params/lr")) << r.err;
  EXPECT_TRUE(contains(r.err, "--label")) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
}

TEST_F(ReportCli, LabelsSeparateOrDeliberatelyPoolRunsOfOtherSettings) {
  // Apart: the override's run in a row of its own.
  Outcome r =
      marlflow({"report", run("s1"), run("s2"), run("lr"), "--label", "lr0.01=" + run("lr")});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "| mappo-smoke | raw_return | ")) << r.out;
  EXPECT_TRUE(contains(r.out, "| lr0.01 | raw_return | ")) << r.out;
  // Together, on purpose: every run of the group labelled.
  r = marlflow({"report", run("s1"), run("lr"), "--label", "all=" + run("s1"), "--label",
                "all=" + run("lr")});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, "| all | raw_return | ")) << r.out;
  EXPECT_TRUE(contains(r.out, " | 200 | 2 | ")) << r.out;
  // One labelled run does not let an unlabelled one of another setting into its group.
  r = marlflow({"report", run("s1"), run("lr"), "--label", "mappo-smoke=" + run("s1")});
  EXPECT_EQ(r.code, 1) << r.out;
  // Malformed labels.
  for (const std::string& bad :
       {std::string("nolabel"), "=" + run("s1"), std::string("x="), "x=" + run("elsewhere")}) {
    r = marlflow({"report", run("s1"), "--label", bad});
    EXPECT_EQ(r.code, 1) << bad;
    EXPECT_TRUE(contains(r.err, "--label '" + bad + "'")) << r.err;
  }
}

TEST_F(ReportCli, RefusesEvalCsvCutAtARowBoundary) {
  const std::vector<std::string> rows = lines(read_all(fs::path(run("s1")) / "eval.csv"));
  ASSERT_EQ(rows.size(), 101u);
  const std::string cut = with_eval_csv("s1", "cut", join(rows, 51));  // header + 50 episodes
  const Outcome r = marlflow({"report", cut});
  EXPECT_EQ(r.code, 1) << r.out;
  const std::string file = (fs::path(cut) / "eval.csv").string();
  EXPECT_TRUE(contains(r.err, file + ": 50 evaluation episodes (the last row is row 51)")) << r.err;
  EXPECT_TRUE(contains(r.err, "summary.json")) << r.err;
  EXPECT_TRUE(contains(r.err, "says 100")) << r.err;
}

TEST_F(ReportCli, RefusesNonFiniteCellInAnyColumnNamingFileAndRow) {
  const std::vector<std::string> rows = lines(read_all(fs::path(run("s1")) / "eval.csv"));
  ASSERT_GE(rows.size(), 6u);
  // Row 6 of the file (episode 4): its last cell, env_steps, is no metric the table shows.
  std::vector<std::string> bad = rows;
  bad[5] = bad[5].substr(0, bad[5].rfind(',')) + ",nan";
  const std::string dir = with_eval_csv("s1", "nan", join(bad, bad.size()));
  const Outcome r = marlflow({"report", dir});
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.err, (fs::path(dir) / "eval.csv").string() + ":6: 'nan' is not finite"))
      << r.err;
}

TEST_F(ReportCli, RefusesEvalCsvThatDisagreesWithItsSummary) {
  std::vector<std::string> rows = lines(read_all(fs::path(run("s1")) / "eval.csv"));
  // Episode 3's raw return changed: the file no longer has the mean summary.json recorded.
  std::string& row = rows[4];
  const size_t a = row.find(',') + 1, b = row.find(',', a);
  row = row.substr(0, a) + "12.5" + row.substr(b);
  const std::string dir = with_eval_csv("s1", "edited", join(rows, rows.size()));
  Outcome r = marlflow({"report", dir});
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.err, "the mean of column 'raw_return'")) << r.err;
  // Two rows swapped: the episode numbers say so.
  rows = lines(read_all(fs::path(run("s1")) / "eval.csv"));
  std::swap(rows[3], rows[4]);
  const std::string swapped = with_eval_csv("s1", "swapped", join(rows, rows.size()));
  r = marlflow({"report", swapped});
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.err, (fs::path(swapped) / "eval.csv").string() + ":4: episode 3"))
      << r.err;
}

TEST_F(ReportCli, ChecksAMarlflowEvalAgainstItsEvalJson) {
  // `marlflow eval --episodes 20` rewrites eval.csv and eval.json (not summary.json).
  const std::string dir = run("reeval");
  fs::remove_all(dir);
  fs::copy(run("s2"), dir, fs::copy_options::recursive);
  Outcome r = marlflow({"eval", dir, "--episodes", "20"});
  ASSERT_EQ(r.code, 0) << r.err;
  r = marlflow({"report", dir});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.out, " | 20 | 1 | ")) << r.out;
  const std::vector<std::string> rows = lines(read_all(fs::path(dir) / "eval.csv"));
  std::ofstream(fs::path(dir) / "eval.csv", std::ios::binary | std::ios::trunc) << join(rows, 11);
  r = marlflow({"report", dir});
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.err, "10 evaluation episodes")) << r.err;
  EXPECT_TRUE(contains(r.err, (fs::path(dir) / "eval.json").string() + " says 20")) << r.err;
}

TEST_F(ReportCli, SplitsEpisodesByLandmarkSpacingFromTheReplayOfEveryEpisode) {
  const std::string dir = run("spaced");
  fs::remove_all(dir);
  fs::copy(run("s1"), dir, fs::copy_options::recursive);
  Outcome r = marlflow({"eval", dir, "--record", "100", "--tag", "rec"});
  ASSERT_EQ(r.code, 0) << r.err;
  // Expected, computed here from the files: each episode's spacing from the replay's landmarks,
  // then the count and mean collision rate of eval-rec.csv's episodes per bin.
  const auto replay = nlohmann::json::parse(read_all(fs::path(dir) / "eval-rec-record.json"));
  const std::vector<std::string> rows = lines(read_all(fs::path(dir) / "eval-rec.csv"));
  ASSERT_EQ(rows.size(), 101u);
  ASSERT_EQ(replay["episodes"].size(), 100u);
  const std::vector<std::string> header = [&] {
    std::vector<std::string> h;
    std::stringstream ss(rows[0]);
    for (std::string c; std::getline(ss, c, ',');) h.push_back(c);
    return h;
  }();
  const size_t col = static_cast<size_t>(std::find(header.begin(), header.end(), "collision_rate") -
                                         header.begin());
  ASSERT_LT(col, header.size());
  int count[3] = {0, 0, 0};
  double collisions[3] = {0, 0, 0};
  for (size_t k = 0; k < 100; ++k) {
    const auto& l = replay["episodes"][k]["landmarks"];
    double d = 1e9;
    for (size_t a = 0; a < l.size(); ++a)
      for (size_t b = a + 1; b < l.size(); ++b)
        d = std::min(d, std::hypot(l[a][0].get<double>() - l[b][0].get<double>(),
                                   l[a][1].get<double>() - l[b][1].get<double>()));
    const int bin = d < 0.3 ? 0 : (d < 0.6 ? 1 : 2);
    std::stringstream ss(rows[k + 1]);
    std::string cell;
    for (size_t c = 0; c <= col; ++c) std::getline(ss, cell, ',');
    ++count[bin];
    collisions[bin] += std::stod(cell);
  }
  ASSERT_GT(count[0], 0);  // 100 uniform layouts: about 18 % have two landmarks within 0.3
  ASSERT_GT(count[2], 0);
  r = marlflow({"report", dir, "--tag", "rec", "--by-spacing", "0.3,0.6"});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string names[3] = {"spacing<0.3", "0.3<=spacing<0.6", "spacing>=0.6"};
  for (int b = 0; b < 3; ++b) {
    if (count[b] == 0) {
      EXPECT_FALSE(contains(r.out, "mappo-smoke@rec " + names[b] + " |")) << r.out;
      continue;
    }
    char mean[32];
    std::snprintf(mean, sizeof mean, "%.3f", collisions[b] / count[b]);
    const std::string row = "| mappo-smoke@rec " + names[b] + " | collision_rate | " + mean;
    EXPECT_TRUE(contains(r.out, row)) << row << "\n" << r.out;
    EXPECT_TRUE(contains(r.out, row + " ± ")) << r.out;
    const size_t at = r.out.find(row);
    const std::string line = r.out.substr(at, r.out.find('\n', at) - at);
    EXPECT_TRUE(contains(line, " | " + std::to_string(count[b]) + " | 1 | ")) << line;
  }
  // The unsplit table is still there, over all 100 episodes.
  EXPECT_TRUE(contains(r.out, "| mappo-smoke@rec | raw_return | ")) << r.out;
}

TEST_F(ReportCli, BySpacingRefusesARunWithoutTheReplayOfEveryEpisodeOrBadEdges) {
  const std::string dir = run("few");
  fs::remove_all(dir);
  fs::copy(run("s2"), dir, fs::copy_options::recursive);
  Outcome r = marlflow({"report", dir, "--by-spacing", "0.3"});
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.err, (fs::path(dir) / "eval-record.json").string() + ": not found"))
      << r.err;
  EXPECT_TRUE(contains(r.err, "marlflow eval " + dir + " --record 100")) << r.err;
  r = marlflow({"eval", dir, "--record", "5", "--tag", "five"});
  ASSERT_EQ(r.code, 0) << r.err;
  r = marlflow({"report", dir, "--tag", "five", "--by-spacing", "0.3"});
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.err, "5 recorded episodes, the evaluation has 100")) << r.err;
  EXPECT_TRUE(contains(r.err, "--record 100 --tag five")) << r.err;
  for (const std::string& bad : {std::string("0.6,0.3"), std::string("0,0.3"), std::string("-1")}) {
    r = marlflow({"report", run("s1"), "--by-spacing", bad});
    EXPECT_EQ(r.code, 1) << bad;
    EXPECT_TRUE(contains(r.err, "--by-spacing: expected increasing positive distances")) << r.err;
  }
}

}  // namespace
