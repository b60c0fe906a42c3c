// render_report_html / render_replay_html (tools/report/html_report.h) on synthetic inputs: the
// results table, the inlined SVG figure, the runs' facts and pipelines, the embedded replay data,
// HTML escaping of everything from data, and nothing fetched from anywhere.
#include "tools/report/html_report.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "tests/tools/report_fixture.h"

namespace {

namespace fs = std::filesystem;
using mf::testing::count;
using nlohmann::ordered_json;

class HtmlReport : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    tmp_ = fs::temp_directory_path() /
           ("mf_html_report_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
    inputs_ = mf::testing::inputs_fixture(tmp_);
  }
  void TearDown() override { fs::remove_all(tmp_); }

  std::string render() {
    auto html = mf::report::render_report_html(inputs_);
    EXPECT_TRUE(html.ok()) << html.status().message();
    return html.ok() ? html.value() : std::string();
  }

  fs::path tmp_;
  mf::report::HtmlReportInputs inputs_;
};

TEST(HtmlReportAssets, PlayerAndStyleAreEmbedded) {
  const std::string_view js = mf::report::asset("player.js");
  const std::string_view css = mf::report::asset("report.css");
  EXPECT_GT(js.size(), 2000u);
  EXPECT_GT(css.size(), 500u);
  EXPECT_NE(js.find("data-frame"), std::string_view::npos);
  EXPECT_NE(js.find("#autoplay"), std::string_view::npos);
  // Inlined into <script>: it must not end the element nor open a comment-like state.
  EXPECT_EQ(js.find("</script"), std::string_view::npos);
  EXPECT_EQ(js.find("<!--"), std::string_view::npos);
  EXPECT_EQ(js.find("<script"), std::string_view::npos);  // the tests count script elements
  EXPECT_EQ(css.find("</style"), std::string_view::npos);
  EXPECT_TRUE(mf::report::asset("missing.js").empty());
}

TEST_F(HtmlReport, IsOneHtml5PageWithInlineStyleAndTitle) {
  const std::string html = render();
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("<meta charset=\"utf-8\">"), std::string::npos);
  EXPECT_NE(html.find("<style>\n" + std::string(mf::report::asset("report.css"))),
            std::string::npos);
  EXPECT_NE(html.find("<title>mf-test report &lt;&amp;&gt;</title>"), std::string::npos);
  EXPECT_NE(html.find("<h1>mf-test report &lt;&amp;&gt;</h1>"), std::string::npos);
  EXPECT_NE(html.find("mf-test-experiment"), std::string::npos);
  EXPECT_NE(html.find("<pre id=\"mf-errors\" hidden></pre>"), std::string::npos);
  EXPECT_NE(html.find(std::string(mf::report::asset("player.js"))), std::string::npos);
  EXPECT_EQ(html.find("mf-test report <&>"), std::string::npos);
}

TEST_F(HtmlReport, ResultsTableHasEveryLabelAndMetricAsMeanStdSeedsAndCi) {
  const std::string html = render();
  const size_t table = html.find("<table class=\"mf-results\">");
  ASSERT_NE(table, std::string::npos);
  const std::string t = html.substr(table, html.find("</table>", table) - table);
  EXPECT_NE(t.find("<th scope=\"row\">gacrl</th>"), std::string::npos) << t;
  EXPECT_NE(t.find("random&lt;/script&gt;&lt;script&gt;alert(1)&lt;/script&gt;"),
            std::string::npos);
  for (const char* h :
       {"shaped return", "min landmark distance", "landmarks covered", "raw return",
        "landmarks covered (τ)", "collision rate", "env steps", "training s", "env steps / s"})
    EXPECT_NE(t.find(std::string("<th>") + h + "</th>"), std::string::npos) << h;
  EXPECT_NE(t.find("108.638 ± 12.500"), std::string::npos);
  EXPECT_NE(t.find("3 seeds · CI [95.250, 121.750]"), std::string::npos);
  EXPECT_NE(t.find("-35.747 ± 11.240"), std::string::npos);
  EXPECT_NE(t.find("0.053 ± 0.060"), std::string::npos);
  EXPECT_NE(t.find("112500 ± 0.000"), std::string::npos);
  EXPECT_NE(t.find("9437 ± 120.000"), std::string::npos);
  // The reference row: marked, null CIs as dashes, metrics it lacks as a dash.
  EXPECT_NE(t.find("<tr class=\"mf-ref\">"), std::string::npos);
  EXPECT_EQ(count(t, "<tr class=\"mf-ref\">"), 1u);
  EXPECT_NE(t.find("-20.500 ± 4.000</span><span class=\"mf-sub\">1 seed · CI [—, —]"),
            std::string::npos);
  EXPECT_NE(t.find("<td>—</td>"), std::string::npos);
  // One row per label, 9 metric cells each.
  EXPECT_EQ(count(t, "<th scope=\"row\">"), 2u);
  EXPECT_EQ(count(t, "<td>"), 18u);
}

TEST_F(HtmlReport, FigureSvgIsInlinedWithoutPrologOrDoctype) {
  const std::string html = render();
  EXPECT_NE(html.find("<figure class=\"mf-figure\" id=\"fig7_1_shaped_return\">"),
            std::string::npos);
  EXPECT_NE(html.find("<h3>Shaped return per label</h3>"), std::string::npos);
  EXPECT_NE(html.find("<figcaption>Bars: mean of the per-seed means; error bars: 95% "
                      "CI.</figcaption>"),
            std::string::npos);
  EXPECT_NE(html.find("<svg viewBox=\"0 0 300 150\""), std::string::npos);
  EXPECT_NE(html.find("mf-test-figure-text"), std::string::npos);
  EXPECT_EQ(html.find("<?xml"), std::string::npos);
  EXPECT_EQ(html.find("<!DOCTYPE svg"), std::string::npos);
  EXPECT_EQ(html.find("svg11.dtd"), std::string::npos);
  // Ids are made the figure's own, references follow.
  EXPECT_NE(html.find("id='mf-fig-fig7_1_shaped_return-gpDot'"), std::string::npos);
  EXPECT_NE(html.find("xlink:href='#mf-fig-fig7_1_shaped_return-gpDot'"), std::string::npos);
}

TEST_F(HtmlReport, MissingFigureFileIsAnErrorNamingIt) {
  inputs_.figures[0].svg = (tmp_ / "nope.svg").string();
  auto html = mf::report::render_report_html(inputs_);
  ASSERT_FALSE(html.ok());
  EXPECT_NE(html.status().message().find((tmp_ / "nope.svg").string()), std::string::npos);
}

TEST_F(HtmlReport, NothingIsFetched) {
  const std::string html = render();
  const auto urls = mf::testing::external_urls(html);
  EXPECT_TRUE(urls.empty()) << urls.size() << " external URLs, first: " << urls.front();
  // The figure's namespace declarations are there (and allowed).
  EXPECT_NE(html.find("xmlns=\"http://www.w3.org/2000/svg\""), std::string::npos);
  EXPECT_EQ(html.find("<script src"), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  EXPECT_EQ(html.find("@import"), std::string::npos);
  EXPECT_EQ(html.find("@font-face"), std::string::npos);
  EXPECT_EQ(html.find("<img"), std::string::npos);
  EXPECT_EQ(html.find("<iframe"), std::string::npos);
}

TEST(ExternalUrls, FlagsFetchesButNotSvgNamespaces) {
  EXPECT_TRUE(mf::testing::external_urls("<svg xmlns=\"http://www.w3.org/2000/svg\" "
                                         "xmlns:xlink=\"http://www.w3.org/1999/xlink\">")
                  .empty());
  EXPECT_EQ(mf::testing::external_urls("<img src=\"https://example.org/x.png\">").size(), 1u);
  EXPECT_EQ(mf::testing::external_urls("<a href=\"http://www.w3.org/2000/svg\">").size(), 1u);
  EXPECT_EQ(mf::testing::external_urls("xmlns=\"http://www.w3.org/2000/svgx\" http://a").size(),
            2u);  // neither is a namespace declaration
}

TEST_F(HtmlReport, ScriptEndTagInDataIsEscapedEverywhere) {
  const std::string html = render();
  // Every </script> closes a <script> the page opened itself: the error handler, the two
  // replays' data and the player.
  EXPECT_EQ(count(html, "<script"), 4u);
  EXPECT_EQ(count(html, "</script>"), 4u);
  EXPECT_EQ(html.find(mf::testing::kNastyLabel), std::string::npos);
  EXPECT_EQ(html.find("<!-- x"), std::string::npos);
  // The replay data parses back to the record exactly.
  const std::string data = mf::testing::script_text(html, "mf-replay-data-0");
  ASSERT_FALSE(data.empty());
  EXPECT_NE(data.find("gacrl<\\/script>\\u003c!-- x"), std::string::npos) << data.substr(0, 200);
  EXPECT_EQ(ordered_json::parse(data), mf::testing::record_fixture());
  EXPECT_EQ(ordered_json::parse(mf::testing::script_text(html, "mf-replay-data-1")),
            mf::testing::plain_record_fixture());
}

TEST_F(HtmlReport, RunsShowManifestSummaryAndThePipelineJson) {
  const std::string html = render();
  const size_t runs = html.find("<section id=\"runs\">");
  ASSERT_NE(runs, std::string::npos);
  const std::string r = html.substr(runs, html.find("</section>", runs) - runs);
  EXPECT_NE(r.find("<h4>seed 1 <code>runs/gacrl-s1</code></h4>"), std::string::npos) << r;
  for (const char* fact :
       {"<th>marlflow_revision</th><td>1424d403f3aa07e359bad8d381cddeba18b192e2</td>",
        "<th>dirty</th><td>yes</td>", "<th>compiler</th><td>GNU</td>",
        "<th>compiler_version</th><td>12.2.0</td>", "<th>cxx_flags</th><td>-O3 -DNDEBUG</td>",
        "<th>build_type</th><td>Release</td>", "<th>cpu_model</th><td>mf-test-cpu</td>",
        "<th>hardware_threads</th><td>2</td>", "<th>threads</th><td>2</td>",
        "<th>hostname</th><td>mf-test-host</td>", "<th>env_steps</th><td>112500</td>",
        "<th>train_s</th><td>11.922</td>", "<th>env_steps_per_s</th><td>9437</td>",
        "<th>gradient_steps</th><td>1200</td>"})
    EXPECT_NE(r.find(fact), std::string::npos) << fact;
  // The exact pipeline, pretty-printed and escaped, in <details><pre>.
  const std::string pretty =
      ordered_json(mf::testing::inputs_fixture(tmp_).labels[0].runs[0].pipeline).dump(2);
  std::string escaped;
  for (char c : pretty) {
    if (c == '<')
      escaped += "&lt;";
    else if (c == '>')
      escaped += "&gt;";
    else if (c == '&')
      escaped += "&amp;";
    else if (c == '"')
      escaped += "&quot;";
    else if (c == '\'')
      escaped += "&#39;";
    else
      escaped += c;
  }
  EXPECT_NE(r.find("<details><summary>pipeline gacrl (JSON)</summary><pre class=\"mf-json\">" +
                   escaped + "</pre></details>"),
            std::string::npos)
      << r;
  EXPECT_NE(r.find("attention &lt;/script&gt; &lt;b&gt;messages&lt;/b&gt; &amp; &#39;quotes&#39;"),
            std::string::npos);
  // The reference label without runs is listed, escaped, and marked.
  EXPECT_NE(r.find("random&lt;/script&gt;"), std::string::npos);
  EXPECT_NE(r.find("<span class=\"mf-badge\">reference</span>"), std::string::npos);
}

TEST_F(HtmlReport, ReplayPlayerRootCarriesDataFrameAndNamesItsData) {
  const std::string html = render();
  EXPECT_NE(html.find("<div class=\"mf-player\" id=\"mf-player-0\" data-frame=\"0\" "
                      "data-replay=\"mf-replay-data-0\">"),
            std::string::npos);
  EXPECT_NE(html.find("<h3>gacrl <span class=\"mf-sub\">seed 1 · "
                      "runs/gacrl-s1/checkpoints/episode-000030.ckpt</span></h3>"),
            std::string::npos);
  EXPECT_NE(html.find("<div class=\"mf-player\" id=\"mf-player-1\" data-frame=\"0\" "
                      "data-replay=\"mf-replay-data-1\">"),
            std::string::npos);
  EXPECT_NE(html.find("<h3>mappo@n3 <span class=\"mf-sub\">seed 2 · "
                      "runs/gacrl-s1/checkpoints/episode-000030.ckpt · tag n3</span></h3>"),
            std::string::npos);
}

TEST_F(HtmlReport, WithoutReplaysThereIsNoPlayer) {
  inputs_.replays.clear();
  const std::string html = render();
  EXPECT_EQ(html.find("class=\"mf-player\""), std::string::npos);
  EXPECT_EQ(html.find(std::string(mf::report::asset("player.js"))), std::string::npos);
  EXPECT_EQ(count(html, "<script"), 1u);  // the error handler only
}

TEST_F(HtmlReport, ReplayPageHoldsThePlayerAndEveryRecord) {
  ordered_json second = mf::testing::record_fixture();
  second["episodes"].erase(1);
  const std::string html = mf::report::render_replay_html(
      "marlflow replay: gacrl</script>",
      {{"gacrl", 1, mf::testing::record_fixture()}, {mf::testing::kNastyLabel, 7, second}});
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("<title>marlflow replay: gacrl&lt;/script&gt;</title>"), std::string::npos);
  EXPECT_NE(html.find(std::string(mf::report::asset("player.js"))), std::string::npos);
  EXPECT_NE(html.find("data-replay=\"mf-replay-data-0\""), std::string::npos);
  EXPECT_NE(html.find("data-replay=\"mf-replay-data-1\""), std::string::npos);
  EXPECT_EQ(ordered_json::parse(mf::testing::script_text(html, "mf-replay-data-0")),
            mf::testing::record_fixture());
  EXPECT_EQ(ordered_json::parse(mf::testing::script_text(html, "mf-replay-data-1")), second);
  EXPECT_NE(html.find("seed 7"), std::string::npos);
  EXPECT_EQ(html.find(mf::testing::kNastyLabel), std::string::npos);
  EXPECT_EQ(count(html, "</script>"), count(html, "<script"));
  EXPECT_TRUE(mf::testing::external_urls(html).empty());
  EXPECT_EQ(html.find("class=\"mf-results\""), std::string::npos);
}

}  // namespace
