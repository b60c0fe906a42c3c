// Test helper: synthetic inputs of the HTML report (a small SVG figure file, a hand-written
// results.json object, one run of a label with its pipeline and manifest, a reference label
// whose name holds "</script>", and a GACRL-like replay of 2 episodes x 3 frames with edges and
// symbols), and the checks shared by the report's tests.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tools/report/html_report.h"

namespace mf::testing {

inline constexpr const char* kNastyLabel = "random</script><script>alert(1)</script>";

inline constexpr const char* kFigureSvg =
    R"(<?xml version="1.0" encoding="utf-8"  standalone="no"?>
<!DOCTYPE svg PUBLIC "-//W3C//DTD SVG 1.1//EN" "http://www.w3.org/Graphics/SVG/1.1/DTD/svg11.dtd">
<svg viewBox="0 0 300 150" width="300" height="150"
 xmlns="http://www.w3.org/2000/svg"
 xmlns:xlink="http://www.w3.org/1999/xlink">
<defs><circle id='gpDot' r='4' fill='#c0392b'/></defs>
<rect x="0" y="0" width="300" height="150" fill="#eef3fb"/>
<rect x="30" y="40" width="60" height="100" fill="#1f77b4"/>
<rect x="120" y="70" width="60" height="70" fill="#ff7f0e"/>
<rect x="210" y="20" width="60" height="120" fill="#2ca02c"/>
<use xlink:href='#gpDot' x='60' y='30'/>
<text x="150" y="14" text-anchor="middle" font-size="12">mf-test-figure-text</text>
</svg>
)";

inline nlohmann::ordered_json metric(double mean, double std, int seeds, nlohmann::ordered_json lo,
                                     nlohmann::ordered_json hi) {
  return {{"mean", mean},      {"std", std},          {"n", seeds * 100},   {"seeds", seeds},
          {"seed_mean", mean}, {"seed_std", std / 3}, {"ci95_low", lo},     {"ci95_high", hi},
          {"iqm", mean},       {"iqm_ci95_low", lo},  {"iqm_ci95_high", hi}};
}

inline nlohmann::ordered_json results_fixture() {
  using nlohmann::ordered_json;
  ordered_json gacrl = {{"label", "gacrl"},
                        {"pipeline", "gacrl"},
                        {"reference", false},
                        {"seeds", {1, 2, 3}},
                        {"runs", {"runs/gacrl-s1", "runs/gacrl-s2", "runs/gacrl-s3"}}};
  gacrl["metrics"] = {{"shaped_return", metric(108.638, 12.5, 3, 95.25, 121.75)},
                      {"min_landmark_distance", metric(0.2439, 0.12, 3, 0.2, 0.29)},
                      {"landmarks_covered", metric(0.1533, 0.2, 3, 0.1, 0.2)},
                      {"raw_return", metric(-35.7468, 11.24, 3, -40.5, -30.25)},
                      {"landmarks_covered_tau", metric(0.37, 0.27, 3, 0.3, 0.44)},
                      {"collision_rate", metric(0.0528, 0.06, 3, 0.04, 0.065)},
                      {"env_steps", metric(112500, 0, 3, 112500, 112500)},
                      {"train_s", metric(11.92, 0.5, 3, 11.1, 12.7)},
                      {"env_steps_per_s", metric(9436.7, 120.0, 3, 9200.0, 9650.0)}};
  ordered_json random = {{"label", kNastyLabel},
                         {"pipeline", "random_policy"},
                         {"reference", true},
                         {"seeds", {1}},
                         {"runs", {"runs/random-s1"}}};
  random["metrics"] = {{"shaped_return", metric(-20.5, 4.0, 1, nullptr, nullptr)},
                       {"raw_return", metric(-90.25, 9.0, 1, nullptr, nullptr)}};
  return {{"format", "marlflow-results"},
          {"version", 1},
          {"experiment", "mf-test-experiment"},
          {"labels", {gacrl, random}}};
}

// Two episodes x three frames, three agents, three landmarks; agents 0 and 1 collide in frame 1
// (closer than 0.3) and nowhere else.
inline nlohmann::ordered_json record_fixture() {
  using nlohmann::ordered_json;
  ordered_json episodes = ordered_json::array();
  for (int e = 0; e < 2; ++e) {
    ordered_json frames = ordered_json::array();
    const double at[3][3][2] = {{{-0.6, 0.2}, {-0.1, 0.3}, {0.5, -0.4}},
                                {{-0.45, 0.2}, {-0.25, 0.3}, {0.5, -0.3}},
                                {{-0.5, 0.35}, {0.05, 0.1}, {0.4, -0.2}}};
    for (int k = 0; k < 3; ++k) {
      ordered_json agents = ordered_json::array();
      for (int a = 0; a < 3; ++a) agents.push_back({at[k][a][0] + 0.05 * e, at[k][a][1]});
      frames.push_back({{"step", k},
                        {"agents", agents},
                        {"actions", {k % 5, (k + 1) % 5, (k + 2) % 5}},
                        {"edges", {{0, 1}, {1, 0}, {2, 1}}},
                        {"symbols", {k, 3, 7 - k}}});
    }
    episodes.push_back(
        {{"env", e}, {"landmarks", {{-0.4, 0.6}, {0.45, -0.35}, {0.0, -0.8}}}, {"frames", frames}});
  }
  return {{"pipeline", "gacrl</script><!-- x"},
          {"checkpoint", "runs/gacrl-s1/checkpoints/episode-000030.ckpt"},
          {"agents", 3},
          {"landmarks", 3},
          {"episode_length", 3},
          {"episodes", episodes}};
}

// The same without edges and symbols (a pipeline without message passing: MAPPO, IPPO), tagged.
inline nlohmann::ordered_json plain_record_fixture() {
  nlohmann::ordered_json r = record_fixture();
  r["pipeline"] = "mappo";
  r["tag"] = "n3";
  for (auto& e : r["episodes"])
    for (auto& f : e["frames"]) {
      f.erase("edges");
      f.erase("symbols");
    }
  return r;
}

// The report's inputs; the figure's SVG is written into `dir`. Replays: GACRL-like, then plain.
inline mf::report::HtmlReportInputs inputs_fixture(const std::filesystem::path& dir) {
  using nlohmann::ordered_json;
  mf::report::HtmlReportInputs in;
  in.title = "mf-test report <&>";
  in.results = results_fixture();
  const std::filesystem::path svg = dir / "fig7_1_shaped_return.svg";
  std::ofstream(svg) << kFigureSvg;
  in.figures.push_back({"fig7_1_shaped_return", "Shaped return per label",
                        "Bars: mean of the per-seed means; error bars: 95% CI.", svg.string(),
                        (dir / "fig7_1_shaped_return.png").string()});
  mf::report::LabelRuns label;
  label.label = "gacrl";
  label.pipeline = "gacrl";
  mf::report::RunRecord run;
  run.dir = "runs/gacrl-s1";
  run.label = "gacrl";
  run.seed = 1;
  run.pipeline = {{"pipeline", "gacrl"},
                  {"description", "attention </script> <b>messages</b> & 'quotes'"},
                  {"seed", 1},
                  {"resources", {{"env", {{"type", "mpe_spread"}, {"params", {{"agents", 3}}}}}}}};
  run.manifest = {{"marlflow_revision", "1424d403f3aa07e359bad8d381cddeba18b192e2"},
                  {"dirty", true},
                  {"compiler", "GNU"},
                  {"compiler_version", "12.2.0"},
                  {"cxx_flags", "-O3 -DNDEBUG"},
                  {"build_type", "Release"},
                  {"cpu_model", "mf-test-cpu"},
                  {"hardware_threads", 2},
                  {"threads", 2},
                  {"hostname", "mf-test-host"}};
  run.summary = {{"pipeline", "gacrl"},    {"seed", 1},
                 {"env_steps", 112500},    {"train_s", 11.9216},
                 {"gradient_steps", 1200}, {"env_steps_per_s", 9436.705}};
  label.runs.push_back(run);
  in.labels.push_back(label);
  mf::report::LabelRuns random;
  random.label = kNastyLabel;
  random.pipeline = "random_policy";
  random.reference = true;
  in.labels.push_back(random);
  in.replays.push_back({"gacrl", 1, record_fixture()});
  in.replays.push_back({"mappo@n3", 2, plain_record_fixture()});
  return in;
}

// Every "http://" / "https://" of `html` that is not one of the two namespace declarations of an
// inlined SVG (xmlns="http://www.w3.org/2000/svg", xmlns:xlink="http://www.w3.org/1999/xlink"):
// the namespace names, which nothing fetches. Returned with some context.
inline std::vector<std::string> external_urls(const std::string& html) {
  static const std::string allowed[] = {"xmlns=\"http://www.w3.org/2000/svg\"",
                                        "xmlns:xlink=\"http://www.w3.org/1999/xlink\""};
  std::vector<std::string> found;
  for (const char* scheme : {"http://", "https://"}) {
    for (size_t at = html.find(scheme); at != std::string::npos; at = html.find(scheme, at + 1)) {
      bool ok = false;
      for (const std::string& a : allowed) {
        const size_t offset = a.find("http");
        if (at >= offset && html.compare(at - offset, a.size(), a) == 0) ok = true;
      }
      if (!ok) found.push_back(html.substr(at >= 40 ? at - 40 : 0, 100));
    }
  }
  return found;
}

inline size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// The text of the embedded replay data element `id` (between its start and end tags).
inline std::string script_text(const std::string& html, const std::string& id) {
  const std::string start = "<script type=\"application/json\" id=\"" + id + "\">";
  const size_t a = html.find(start);
  if (a == std::string::npos) return {};
  const size_t b = html.find("</script>", a);
  if (b == std::string::npos) return {};
  return html.substr(a + start.size(), b - a - start.size());
}

}  // namespace mf::testing
