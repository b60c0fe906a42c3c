// The HTML report in a real browser: Debian's headless Chromium (/usr/bin/chromium, installed by
// tools/setup.sh) loads a report rendered from synthetic inputs with #autoplay; the dumped DOM
// must show no script error (#mf-errors empty) and a player that played (data-frame past 0); the
// screenshot is a real, non-blank image; Chromium's console log has no error. A page with a
// deliberate uncaught throw and a broken replay record proves that both error channels (the DOM
// and the console log) report what they should.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "tests/tools/cli_process.h"
#include "tests/tools/png_image.h"
#include "tests/tools/report_fixture.h"
#include "tools/report/html_report.h"

namespace {

namespace fs = std::filesystem;

const char* const kChromium = "/usr/bin/chromium";

const auto& read_all = mf::testing::read_file;

struct Browser {
  int code = -1;
  std::string out, err;  // stdout (the DOM with --dump-dom), stderr (the log)
};

class ReportBrowser : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(::access(kChromium, X_OK), 0)
        << kChromium << " is missing: run tools/setup.sh (it installs Debian's chromium, which "
        << "the HTML report's browser test needs)";
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    tmp_ = fs::temp_directory_path() /
           ("mf_report_browser_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
  }
  void TearDown() override { fs::remove_all(tmp_); }

  fs::path write_page(const std::string& name, const std::string& html) {
    const fs::path p = tmp_ / name;
    std::ofstream(p, std::ios::binary) << html;
    return p;
  }

  // Chromium headless on file://PAGE#autoplay with `extra` flags, under `timeout 60`.
  Browser chromium(const fs::path& page, const std::vector<std::string>& extra) {
    const fs::path out = tmp_ / ("out_" + std::to_string(runs_) + ".txt");
    const fs::path err = tmp_ / ("err_" + std::to_string(runs_) + ".txt");
    const fs::path profile = tmp_ / ("profile_" + std::to_string(runs_));
    ++runs_;
    std::vector<std::string> args = {"timeout",
                                     "60",
                                     kChromium,
                                     "--headless",
                                     "--no-sandbox",
                                     "--disable-gpu",
                                     "--disable-background-networking",
                                     "--no-first-run",
                                     "--user-data-dir=" + profile.string(),
                                     "--enable-logging=stderr",
                                     "--v=0",
                                     "--virtual-time-budget=3000"};
    args.insert(args.end(), extra.begin(), extra.end());
    args.push_back("file://" + page.string() + "#autoplay");
    const pid_t pid = ::fork();
    if (pid == 0) {
      const int o = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (o >= 0) ::dup2(o, 1);
      if (e >= 0) ::dup2(e, 2);
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv("/usr/bin/timeout", argv.data());
      ::_exit(127);
    }
    Browser b;
    int status = 0;
    ::waitpid(pid, &status, 0);
    b.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    b.out = read_all(out);
    b.err = read_all(err);
    return b;
  }

  fs::path tmp_;
  int runs_ = 0;
};

// The text of <pre id="mf-errors" ...>...</pre> in a dumped DOM (npos-safe: "" if absent, and
// a marker when the element itself is missing).
std::string dom_errors(const std::string& dom) {
  const size_t a = dom.find("<pre id=\"mf-errors\"");
  if (a == std::string::npos) return "<no #mf-errors element>";
  const size_t open_end = dom.find('>', a);
  const size_t b = dom.find("</pre>", open_end);
  return dom.substr(open_end + 1, b - open_end - 1);
}

// data-frame of every .mf-player in a dumped DOM, in document order.
std::vector<int> player_frames(const std::string& dom) {
  std::vector<int> frames;
  static const std::regex player("<div class=\"mf-player\"[^>]*>");
  static const std::regex frame("data-frame=\"([0-9]+)\"");
  for (auto it = std::sregex_iterator(dom.begin(), dom.end(), player); it != std::sregex_iterator();
       ++it) {
    std::smatch m;
    const std::string tag = it->str();
    frames.push_back(std::regex_search(tag, m, frame) ? std::stoi(m[1]) : -1);
  }
  return frames;
}

// Lines of Chromium's log that report a script problem: an uncaught exception, or a console
// message (logged as "INFO:CONSOLE(...)" / ":CONSOLE:") whose text says error.
std::vector<std::string> console_errors(const std::string& log) {
  std::vector<std::string> bad;
  std::stringstream ss(log);
  std::string line;
  while (std::getline(ss, line)) {
    std::string lower = line;
    for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    const bool console = line.find("CONSOLE") != std::string::npos;
    if (line.find("Uncaught") != std::string::npos ||
        (console && lower.find("error") != std::string::npos))
      bad.push_back(line);
  }
  return bad;
}

std::string join(const std::vector<std::string>& lines) {
  std::string s;
  for (const auto& l : lines) s += l + "\n";
  return s;
}

TEST_F(ReportBrowser, ReportPlaysWithoutErrors) {
  auto html = mf::report::render_report_html(mf::testing::inputs_fixture(tmp_));
  ASSERT_TRUE(html.ok()) << html.status().message();
  const fs::path page = write_page("report.html", html.value());
  const Browser b = chromium(page, {"--dump-dom"});
  ASSERT_EQ(b.code, 0) << b.err;
  ASSERT_NE(b.out.find("</html>"), std::string::npos) << "no DOM dumped:\n" << b.err;
  EXPECT_EQ(dom_errors(b.out), "");
  EXPECT_EQ(console_errors(b.err), std::vector<std::string>{}) << join(console_errors(b.err));
  // Both played: autoplay ran the first episode (3 frames) to its end.
  EXPECT_EQ(player_frames(b.out), (std::vector<int>{2, 2}));
  // The players drew the world and their controls: the GACRL replay with its 3 edges and the
  // symbols, the plain one without.
  EXPECT_EQ(mf::testing::count(b.out, "step 2 / 2"), 2u);
  EXPECT_EQ(mf::testing::count(b.out, "<svg class=\"mf-world\" role=\"img\" viewBox=\""), 2u);
  EXPECT_EQ(mf::testing::count(b.out, "<g class=\"mf-agent\""), 6u);
  EXPECT_EQ(mf::testing::count(b.out, "data-collisions=\"0\""), 2u);
  EXPECT_EQ(mf::testing::count(b.out, "<g class=\"mf-landmark\""), 6u);
  EXPECT_EQ(mf::testing::count(b.out, "class=\"mf-edge\""), 3u);
  EXPECT_EQ(mf::testing::count(b.out, ">m="), 3u);
  EXPECT_NE(b.out.find(">m=2</text>"), std::string::npos);  // agent 0's symbol at frame 2
  EXPECT_EQ(mf::testing::count(b.out, "<th>hears</th>"), 1u);
  EXPECT_EQ(mf::testing::count(b.out, "<option value=\""), 2u * (2u + 5u));  // episodes, speeds
  EXPECT_NE(b.out.find("mf-test-figure-text"), std::string::npos);
}

// End to end: the report.html that `marlflow compare` writes from real smoke runs (its gnuplot
// figures inlined, a MAPPO and a GACRL replay) renders without errors and its players play.
TEST_F(ReportBrowser, TheReportOfARealComparisonPlaysWithoutErrors) {
  const std::string pipelines = std::string(MF_SOURCE_DIR) + "/pipelines/";
  const fs::path experiment = tmp_ / "experiment.json";
  std::ofstream(experiment) << R"({"format": "marlflow-experiment", "version": 1, "name": "e2e",
    "seeds": [1], "record": 2,
    "runs": [{"label": "MAPPO", "pipeline": ")"
                            << pipelines << R"(mappo_smoke.json"},
             {"label": "GACRL", "pipeline": ")"
                            << pipelines << R"(gacrl_smoke.json",
              "set": ["schedule.episodes=3"]}],
    "references": [{"label": "random", "pipeline": ")"
                            << pipelines << R"(random.json",
                    "set": ["resources.env.params.envs=8", "evaluation.episodes=8"]}]})";
  const fs::path out = tmp_ / "out";
  const auto r = mf::testing::run_marlflow(
      {"compare", experiment.string(), "--out", out.string(), "--jobs", "2"}, tmp_ / "compare");
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  const Browser b = chromium(out / "report.html", {"--dump-dom"});
  ASSERT_EQ(b.code, 0) << b.err;
  ASSERT_NE(b.out.find("</html>"), std::string::npos) << "no DOM dumped:\n" << b.err;
  EXPECT_EQ(dom_errors(b.out), "");
  EXPECT_EQ(console_errors(b.err), std::vector<std::string>{}) << join(console_errors(b.err));
  // One player per label (the reference too), each played to the last frame of its episode.
  const std::vector<int> frames = player_frames(b.out);
  ASSERT_EQ(frames.size(), 3u);
  for (int f : frames) EXPECT_GT(f, 0);
  EXPECT_GT(mf::testing::count(b.out, "class=\"mf-edge\""), 0u);  // GACRL's edges
  // The six comparison figures are inlined as SVG, each naming the labels in its legend.
  EXPECT_GE(mf::testing::count(b.out, "<svg"), 6u + 3u);
  EXPECT_NE(b.out.find("Raw return during training"), std::string::npos);
}

TEST_F(ReportBrowser, ScreenshotIsARealImage) {
  auto html = mf::report::render_report_html(mf::testing::inputs_fixture(tmp_));
  ASSERT_TRUE(html.ok()) << html.status().message();
  const fs::path page = write_page("report.html", html.value());
  const fs::path png = tmp_ / "shot.png";
  const Browser b = chromium(page, {"--screenshot=" + png.string(), "--window-size=1200,900"});
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_EQ(console_errors(b.err), std::vector<std::string>{}) << join(console_errors(b.err));
  const mf::testing::PngImage img = mf::testing::read_png(png.string());
  ASSERT_TRUE(img.ok) << img.error << "\n" << b.err;
  EXPECT_EQ(img.width, 1200u);
  EXPECT_EQ(img.height, 900u);
  EXPECT_GT(img.distinct_colours(), 20u);
}

TEST_F(ReportBrowser, ErrorsReachTheDomAndTheConsoleLog) {
  // Replay 0 is fine, replay 1's record is broken (the player refuses it), and the page throws.
  nlohmann::ordered_json broken = mf::testing::record_fixture();
  broken["episodes"] = 7;
  std::string html = mf::report::render_replay_html(
      "errors", {{"good", 1, mf::testing::record_fixture()}, {"broken", 2, broken}});
  const size_t body_end = html.rfind("</body>");
  ASSERT_NE(body_end, std::string::npos);
  html.insert(body_end, "<script>throw new Error(\"mf-deliberate-error\");</script>\n");
  const fs::path page = write_page("errors.html", html);
  const Browser b = chromium(page, {"--dump-dom"});
  ASSERT_EQ(b.code, 0) << b.err;
  const std::string errors = dom_errors(b.out);
  EXPECT_NE(errors.find("mf-deliberate-error"), std::string::npos) << errors;
  EXPECT_NE(errors.find("replay 1: the record has no episodes"), std::string::npos) << errors;
  const std::string log = join(console_errors(b.err));
  EXPECT_NE(log.find("Uncaught Error: mf-deliberate-error"), std::string::npos) << b.err;
  EXPECT_NE(log.find("marlflow player error: replay 1: the record has no episodes"),
            std::string::npos)
      << b.err;
  // The broken replay says so in the page; the good one still played.
  EXPECT_NE(b.out.find("Cannot show this replay: the record has no episodes"), std::string::npos);
  EXPECT_EQ(player_frames(b.out), (std::vector<int>{2, 0}));
}

}  // namespace
