// tools/report/figures: the comparison's and the sweep's figures drawn by the real gnuplot from
// hand-made run directories (pipeline.json and a metrics.csv of known values) and a hand-written
// results.json: the SVGs are well-formed XML naming every label, the PNGs decode at the
// requested size and are not blank, the .dat files hold the hand-computed window means, bands
// and confidence intervals, the same inputs give the same bytes, and the errors name the run
// directory, the column, the figure or how to install gnuplot.
#include "tools/report/figures.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "tests/tools/png_image.h"

namespace mf::report {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

constexpr int kWindow = 50;

std::string read(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

// Well-formed XML by tag balance: an <?xml prolog, the root element <svg>, every element closed
// in order, nothing outside the root but comments, declarations and white space.
std::string xml_error(const std::string& x) {
  if (x.rfind("<?xml", 0) != 0) return "no <?xml prolog";
  std::vector<std::string> open;
  bool root_seen = false;
  size_t i = 0;
  while (i < x.size()) {
    if (x[i] != '<') {
      if (open.empty() && !std::isspace(static_cast<unsigned char>(x[i])))
        return "text outside the root at " + std::to_string(i);
      ++i;
      continue;
    }
    if (x.compare(i, 4, "<!--") == 0) {
      size_t e = x.find("-->", i);
      if (e == std::string::npos) return "unclosed comment";
      i = e + 3;
      continue;
    }
    if (x.compare(i, 9, "<![CDATA[") == 0) {
      size_t e = x.find("]]>", i);
      if (e == std::string::npos) return "unclosed CDATA";
      i = e + 3;
      continue;
    }
    if (x.compare(i, 2, "<?") == 0) {
      size_t e = x.find("?>", i);
      if (e == std::string::npos) return "unclosed processing instruction";
      i = e + 2;
      continue;
    }
    if (x.compare(i, 2, "<!") == 0) {  // <!DOCTYPE ...>, quoted parts may hold '>'
      size_t j = i + 2;
      char quote = 0;
      for (; j < x.size(); ++j) {
        if (quote) {
          if (x[j] == quote) quote = 0;
        } else if (x[j] == '"' || x[j] == '\'') {
          quote = x[j];
        } else if (x[j] == '>') {
          break;
        }
      }
      if (j == x.size()) return "unclosed declaration";
      i = j + 1;
      continue;
    }
    // A tag: scan to its '>' outside quoted attribute values.
    size_t j = i + 1;
    char quote = 0;
    for (; j < x.size(); ++j) {
      if (quote) {
        if (x[j] == quote) quote = 0;
      } else if (x[j] == '"' || x[j] == '\'') {
        quote = x[j];
      } else if (x[j] == '<') {
        return "'<' inside a tag at " + std::to_string(j);
      } else if (x[j] == '>') {
        break;
      }
    }
    if (j == x.size()) return "unclosed tag at " + std::to_string(i);
    std::string tag = x.substr(i + 1, j - i - 1);
    i = j + 1;
    if (!tag.empty() && tag[0] == '/') {
      std::string name = tag.substr(1);
      while (!name.empty() && std::isspace(static_cast<unsigned char>(name.back())))
        name.pop_back();
      if (open.empty() || open.back() != name)
        return "</" + name + "> closes " + (open.empty() ? std::string("nothing") : open.back());
      open.pop_back();
      continue;
    }
    const bool self_closing = !tag.empty() && tag.back() == '/';
    std::string name = tag.substr(0, tag.find_first_of(" \t\r\n/"));
    if (name.empty()) return "empty tag name";
    if (open.empty()) {
      if (root_seen) return "a second root element <" + name + ">";
      if (name != "svg") return "the root is <" + name + ">, not <svg>";
      root_seen = true;
    }
    if (!self_closing) open.push_back(name);
  }
  if (!root_seen) return "no root element";
  if (!open.empty()) return "<" + open.back() + "> is not closed";
  return "";
}

// The SVG's text with the XML entities gnuplot writes decoded.
std::string svg_text(const std::string& svg) {
  std::string s = svg;
  const std::pair<const char*, const char*> entities[] = {
      {"&lt;", "<"},  {"&gt;", ">"},   {"&quot;", "\""}, {"&apos;", "'"},
      {"&#39;", "'"}, {"&#34;", "\""}, {"&amp;", "&"}};
  for (const auto& [from, to] : entities)
    for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + 1))
      s.replace(p, std::strlen(from), to);
  return s;
}

// A .dat file's data blocks (separated by two blank lines): rows of numbers (NaN as nan).
std::vector<std::vector<std::vector<double>>> dat_blocks(const std::string& text) {
  std::vector<std::vector<std::vector<double>>> blocks(1);
  std::istringstream in(text);
  int blank = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) {
      if (++blank == 2 && !blocks.back().empty()) blocks.emplace_back();
      continue;
    }
    blank = 0;
    if (line[0] == '#') continue;
    std::istringstream cells(line);
    std::vector<double> row;
    for (std::string c; cells >> c;) row.push_back(c == "NaN" ? NAN : std::strtod(c.c_str(), 0));
    blocks.back().push_back(row);
  }
  if (blocks.back().empty()) blocks.pop_back();
  return blocks;
}

// A metric object of results.json.
json metric(double seed_mean, double lo, double hi, int seeds) {
  json m;
  m["mean"] = seed_mean;
  m["std"] = 1.0;
  m["n"] = 10 * seeds;
  m["seeds"] = seeds;
  m["seed_mean"] = seed_mean;
  m["seed_std"] = seeds > 1 ? json(0.5) : json();
  m["ci95_low"] = seeds > 1 ? json(lo) : json();
  m["ci95_high"] = seeds > 1 ? json(hi) : json();
  m["iqm"] = seed_mean;
  m["iqm_ci95_low"] = lo;
  m["iqm_ci95_high"] = hi;
  return m;
}

// One label of the comparison: its name, seeds, metrics.csv row counts per seed and columns.
struct LabelSpec {
  std::string name;
  bool reference = false;
  std::vector<int> rows;   // per seed
  bool schedules = false;  // entropy_coef, coverage_threshold, local_ratio
  double base = 0;         // offset of its values
};

// The value written for (label, seed, row, column): exact in binary (quarters).
double value(const LabelSpec& l, int seed, int row, int column) {
  return l.base + 2.0 * seed + 0.25 * ((row * (column + 3) + seed) % 11) - 0.5 * column +
         0.125 * (row / 25);
}

class FiguresTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // Spaces and a quote in every path: the script must quote its file names.
    root_ = fs::temp_directory_path() /
            ("mf figures 'q' " + std::to_string(::getpid()) + " " +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
    specs_ = {{"alpha", false, {200, 200}, true, 10.0},
              {"beta's \"long\" label", false, {200, 220}, false, -5.0},
              {"gamma", false, {200}, false, 0.0},
              {"random", true, {}, false, 0.0}};
  }
  void TearDown() override { fs::remove_all(root_); }

  static const std::vector<std::string>& columns() {
    static const std::vector<std::string> c = {"raw_return", "landmarks_covered", "collision_rate"};
    return c;
  }

  fs::path run_dir(size_t label, size_t seed) const {
    return root_ / "runs" / ("label" + std::to_string(label) + "-s" + std::to_string(seed + 1));
  }

  // Writes the run directories and returns the labels (runs by directory and seed).
  std::vector<LabelRuns> make_runs(const std::string& drop_column = "") const {
    std::vector<LabelRuns> out;
    for (size_t li = 0; li < specs_.size(); ++li) {
      const LabelSpec& l = specs_[li];
      LabelRuns lr;
      lr.label = l.name;
      lr.pipeline = "p" + std::to_string(li);
      lr.reference = l.reference;
      for (size_t s = 0; s < l.rows.size(); ++s) {
        const fs::path dir = run_dir(li, s);
        write(dir / "pipeline.json", "{}\n");
        std::string csv = "episode,env";
        for (const std::string& c : columns())
          if (c != drop_column) csv += "," + c;
        if (l.schedules) csv += ",entropy_coef,coverage_threshold,local_ratio";
        csv += "\n";
        for (int r = 0; r < l.rows[s]; ++r) {
          csv += std::to_string(r / 2) + "," + std::to_string(r % 2);
          for (size_t c = 0; c < columns().size(); ++c)
            if (columns()[c] != drop_column)
              csv += "," + std::to_string(value(l, int(s) + 1, r, int(c)));
          if (l.schedules)
            csv += "," + std::to_string(0.01 - 0.00004 * r) + "," +
                   std::to_string(0.5 - 0.001 * r) + "," + std::to_string(1.0 - 0.0025 * r);
          csv += "\n";
        }
        write(dir / "metrics.csv", csv);
        RunRecord run;
        run.dir = dir.string();
        run.label = l.name;
        run.seed = s + 1;
        lr.runs.push_back(run);
      }
      out.push_back(lr);
    }
    return out;
  }

  json results() const {
    json r;
    r["format"] = "marlflow-results";
    r["version"] = 1;
    r["experiment"] = "figures test";
    r["labels"] = json::array();
    for (size_t li = 0; li < specs_.size(); ++li) {
      const LabelSpec& l = specs_[li];
      json e;
      e["label"] = l.name;
      e["pipeline"] = "p" + std::to_string(li);
      e["reference"] = l.reference;
      const int seeds = l.reference ? 1 : int(l.rows.size());
      e["seeds"] = json::array();
      e["runs"] = json::array();
      for (int s = 0; s < seeds; ++s) {
        e["seeds"].push_back(s + 1);
        e["runs"].push_back(run_dir(li, size_t(s)).string());
      }
      const double k = double(li);
      e["metrics"]["raw_return"] = metric(-40 - k, -42 - k, -38 - k, seeds);
      e["metrics"]["shaped_return"] = metric(50 + 10 * k, 45 + 10 * k, 55 + 10 * k, seeds);
      e["metrics"]["landmarks_covered"] =
          metric(0.1 + 0.1 * k, 0.05 + 0.1 * k, 0.15 + 0.1 * k, seeds);
      e["metrics"]["landmarks_covered_tau"] =
          metric(0.2 + 0.1 * k, 0.12 + 0.1 * k, 0.28 + 0.1 * k, seeds);
      e["metrics"]["collision_rate"] =
          metric(0.03 + 0.01 * k, 0.02 + 0.01 * k, 0.04 + 0.01 * k, seeds);
      r["labels"].push_back(e);
    }
    return r;
  }

  Result<std::vector<Figure>> draw(const std::string& out, FigureOptions options = {}) {
    options.curve_window = kWindow;
    return write_comparison_figures(results(), make_runs(), (root_ / out).string(), options);
  }

  fs::path root_;
  std::vector<LabelSpec> specs_;
};

void expect_error(const Status& s, const std::string& part) {
  ASSERT_FALSE(s.ok()) << "expected an error with: " << part;
  EXPECT_NE(s.message().find(part), std::string::npos) << s.message();
}

void expect_image(const Figure& f, const std::vector<std::string>& names) {
  SCOPED_TRACE(f.id);
  EXPECT_FALSE(f.title.empty());
  EXPECT_FALSE(f.caption.empty());
  const std::string svg = read(f.svg);
  ASSERT_FALSE(svg.empty()) << f.svg;
  EXPECT_EQ(xml_error(svg), "");
  const std::string text = svg_text(svg);
  for (const std::string& n : names) EXPECT_NE(text.find(n), std::string::npos) << n;
  EXPECT_NE(text.find(f.title), std::string::npos);
  EXPECT_NE(svg.find("width=\"800\" height=\"500\""), std::string::npos);
  const testing::PngImage png = testing::read_png(f.png);
  ASSERT_TRUE(png.ok) << png.error;
  EXPECT_EQ(png.width, 1000u);
  EXPECT_EQ(png.height, 625u);
  EXPECT_GT(png.distinct_colours(), 10u);
}

TEST(FiguresXmlCheck, CatchesBrokenSvg) {
  const std::string ok =
      "<?xml version=\"1.0\"?>\n<!DOCTYPE svg PUBLIC \"-//W3C//DTD SVG 1.1//EN\" "
      "\"x.dtd\">\n<svg a='>'><g><text>a &amp; b</text><path d='M0'/></g>"
      "<!-- <g> --></svg>\n";
  EXPECT_EQ(xml_error(ok), "");
  EXPECT_NE(xml_error(ok.substr(ok.find("<svg"))), "");             // no prolog
  EXPECT_NE(xml_error(ok.substr(0, ok.size() - 8)), "");            // cut: </svg> missing
  EXPECT_NE(xml_error("<?xml?><svg><g></svg></g>"), "");            // crossed
  EXPECT_NE(xml_error("<?xml?><html></html>"), "");                 // not an SVG
  EXPECT_NE(xml_error("<?xml?><svg><g><text>x</text></svg>"), "");  // <g> not closed
}

TEST_F(FiguresTest, ComparisonFiguresAreWellFormedImagesNamingEveryLabel) {
  auto figs = draw("figures");
  ASSERT_TRUE(figs.ok()) << figs.status().message();
  std::vector<std::string> ids;
  for (const Figure& f : figs.value()) ids.push_back(f.id);
  EXPECT_EQ(ids, (std::vector<std::string>{"fig7_1_shaped_return", "fig7_2_landmarks_covered",
                                           "fig7_3_raw_return_curve", "coverage_curve",
                                           "collision_curve", "exploration_curriculum"}));
  std::vector<std::string> all;
  for (const LabelSpec& l : specs_) all.push_back(l.name);
  for (const Figure& f : figs.value()) {
    EXPECT_EQ(fs::path(f.svg).parent_path(), root_ / "figures");
    EXPECT_TRUE(fs::exists(root_ / "figures" / (f.id + ".gp")));
    EXPECT_TRUE(fs::exists(root_ / "figures" / (f.id + ".dat")));
    EXPECT_FALSE(fs::exists(root_ / "figures" / (f.id + ".log")));  // gnuplot said nothing
    // The exploration figure: only alpha logs the schedules.
    if (f.id == "exploration_curriculum") {
      expect_image(f, {"alpha", "coverage threshold (solid)", "local ratio (dashed)"});
      const std::string text = svg_text(read(f.svg));
      EXPECT_EQ(text.find("gamma"), std::string::npos);
    } else {
      expect_image(f, all);
    }
  }
  // The reference is a dashed line in the curves, not a curve: its legend says so.
  EXPECT_NE(svg_text(read(figs.value()[2].svg)).find("random (reference, evaluation)"),
            std::string::npos);
  // One seed: gamma has no error bar and no band, and the captions say so.
  EXPECT_NE(figs.value()[0].caption.find("No error bar for gamma"), std::string::npos)
      << figs.value()[0].caption;
  EXPECT_NE(figs.value()[2].caption.find("No band for gamma"), std::string::npos)
      << figs.value()[2].caption;
  EXPECT_NE(figs.value()[2].caption.find("common prefix"), std::string::npos);
  // The band is drawn transparent under the lines.
  const std::string gp = read(root_ / "figures" / "fig7_3_raw_return_curve.gp");
  EXPECT_NE(gp.find("filledcurves fs transparent solid 0.2"), std::string::npos);
  EXPECT_LT(gp.find("filledcurves"), gp.find("with lines"));
}

// The expected curve of one label and column, computed from the values written.
struct Expected {
  std::vector<double> episode, mean, std;
};
Expected expected_curve(const LabelSpec& l, int column) {
  int rows = l.rows.front();
  for (int r : l.rows) rows = std::min(rows, r);
  Expected e;
  for (int w = 0; w + kWindow <= rows; w += kWindow) {
    std::vector<double> seed_means;
    for (size_t s = 0; s < l.rows.size(); ++s) {
      double sum = 0;
      for (int r = w; r < w + kWindow; ++r) sum += value(l, int(s) + 1, r, column);
      seed_means.push_back(sum / kWindow);
    }
    double m = 0;
    for (double v : seed_means) m += v;
    m /= double(seed_means.size());
    double ss = 0;
    for (double v : seed_means) ss += (v - m) * (v - m);
    e.episode.push_back(w + kWindow);
    e.mean.push_back(m);
    e.std.push_back(seed_means.size() > 1 ? std::sqrt(ss / double(seed_means.size() - 1)) : NAN);
  }
  return e;
}

TEST_F(FiguresTest, CurveDataHoldTheWindowMeansAndBandsOverSeeds) {
  auto figs = draw("figures");
  ASSERT_TRUE(figs.ok()) << figs.status().message();
  const char* files[] = {"fig7_3_raw_return_curve.dat", "coverage_curve.dat",
                         "collision_curve.dat"};
  for (int column = 0; column < 3; ++column) {
    SCOPED_TRACE(files[column]);
    auto blocks = dat_blocks(read(root_ / "figures" / files[column]));
    ASSERT_EQ(blocks.size(), 4u);  // alpha, beta, gamma, the reference line
    for (size_t li = 0; li < 3; ++li) {
      const Expected e = expected_curve(specs_[li], column);
      ASSERT_EQ(e.episode.size(), 4u);  // 200 rows (beta: the common prefix) / 50
      ASSERT_EQ(blocks[li].size(), e.episode.size()) << "label " << li;
      for (size_t w = 0; w < e.episode.size(); ++w) {
        const auto& row = blocks[li][w];
        ASSERT_EQ(row.size(), 5u);
        EXPECT_EQ(row[0], e.episode[w]);
        EXPECT_NEAR(row[1], e.mean[w], 1e-12 * (1 + std::fabs(e.mean[w])));
        if (specs_[li].rows.size() > 1) {
          EXPECT_GT(e.std[w], 0);
          EXPECT_NEAR(row[2], e.std[w], 1e-12);
          EXPECT_NEAR(row[3], e.mean[w] - e.std[w], 1e-12 * (1 + std::fabs(e.mean[w])));
          EXPECT_NEAR(row[4], e.mean[w] + e.std[w], 1e-12 * (1 + std::fabs(e.mean[w])));
        } else {
          EXPECT_TRUE(std::isnan(row[2]) && std::isnan(row[3]) && std::isnan(row[4]));
        }
      }
    }
    // The reference: a horizontal line at its evaluation seed_mean across the curves' range.
    const double ref = results()["labels"][3]["metrics"][columns()[size_t(column)]]["seed_mean"];
    ASSERT_EQ(blocks[3].size(), 2u);
    EXPECT_EQ(blocks[3][0][1], ref);
    EXPECT_EQ(blocks[3][1][1], ref);
    EXPECT_EQ(blocks[3][0][0], 50);
    EXPECT_EQ(blocks[3][1][0], 200);
  }
  // The schedules of alpha: entropy_coef, coverage_threshold, local_ratio window means.
  auto blocks = dat_blocks(read(root_ / "figures" / "exploration_curriculum.dat"));
  ASSERT_EQ(blocks.size(), 3u);
  ASSERT_EQ(blocks[0].size(), 4u);
  double sum = 0;
  for (int r = 50; r < 100; ++r) sum += std::stod(std::to_string(0.01 - 0.00004 * r));
  EXPECT_NEAR(blocks[0][1][1], sum / 50, 1e-15);
  EXPECT_NEAR(blocks[2][3][1], 1.0 - 0.0025 * 174.5, 1e-12);
}

TEST_F(FiguresTest, BarDataHoldTheConfidenceIntervalsAndNoneForOneSeed) {
  auto figs = draw("figures");
  ASSERT_TRUE(figs.ok()) << figs.status().message();
  const json res = results();
  auto bars = dat_blocks(read(root_ / "figures" / "fig7_1_shaped_return.dat"));
  ASSERT_EQ(bars.size(), 1u);
  ASSERT_EQ(bars[0].size(), 4u);
  auto cov = dat_blocks(read(root_ / "figures" / "fig7_2_landmarks_covered.dat"));
  ASSERT_EQ(cov.size(), 1u);
  ASSERT_EQ(cov[0].size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    SCOPED_TRACE(specs_[i].name);
    const json& m = res["labels"][i]["metrics"];
    const auto& row = bars[0][i];
    ASSERT_EQ(row.size(), 5u);
    EXPECT_EQ(row[0], double(i));
    EXPECT_EQ(row[1], m["shaped_return"]["seed_mean"].get<double>());
    EXPECT_EQ(row[4], specs_[i].reference ? 1.0 : 0.0);
    const auto& c = cov[0][i];
    ASSERT_EQ(c.size(), 8u);
    EXPECT_EQ(c[1], m["landmarks_covered"]["seed_mean"].get<double>());
    EXPECT_EQ(c[4], m["landmarks_covered_tau"]["seed_mean"].get<double>());
    if (m["shaped_return"]["ci95_low"].is_null()) {  // gamma, random: one seed
      EXPECT_TRUE(std::isnan(row[2]) && std::isnan(row[3]));
      EXPECT_TRUE(std::isnan(c[2]) && std::isnan(c[6]));
    } else {
      EXPECT_EQ(row[2], m["shaped_return"]["ci95_low"].get<double>());
      EXPECT_EQ(row[3], m["shaped_return"]["ci95_high"].get<double>());
      EXPECT_EQ(c[2], m["landmarks_covered"]["ci95_low"].get<double>());
      EXPECT_EQ(c[3], m["landmarks_covered"]["ci95_high"].get<double>());
      EXPECT_EQ(c[5], m["landmarks_covered_tau"]["ci95_low"].get<double>());
      EXPECT_EQ(c[6], m["landmarks_covered_tau"]["ci95_high"].get<double>());
    }
  }
  // Full precision: 0.1 + 0.1 * 2 is not 0.3.
  EXPECT_NE(read(root_ / "figures" / "fig7_2_landmarks_covered.dat").find("0.30000000000000004"),
            std::string::npos);
  // The reference bars are grey, the error bars drawn from columns 3 and 4.
  const std::string gp = read(root_ / "figures" / "fig7_1_shaped_return.gp");
  EXPECT_NE(gp.find("title 'reference policy'"), std::string::npos);
  EXPECT_NE(gp.find("using 1:2:3:4 with yerrorbars"), std::string::npos);
  EXPECT_NE(gp.find("set datafile missing 'NaN'"), std::string::npos);
}

TEST_F(FiguresTest, SameInputsGiveIdenticalScriptsAndData) {
  auto a = draw("a");
  ASSERT_TRUE(a.ok()) << a.status().message();
  auto b = draw("b");
  ASSERT_TRUE(b.ok()) << b.status().message();
  ASSERT_EQ(a.value().size(), b.value().size());
  for (const Figure& f : a.value())
    for (const char* ext : {".gp", ".dat"}) {
      const std::string x = read(root_ / "a" / (f.id + ext));
      EXPECT_FALSE(x.empty());
      EXPECT_EQ(x, read(root_ / "b" / (f.id + ext))) << f.id << ext;
    }
  // Drawn again into the same directory: the same bytes.
  const std::string before = read(root_ / "a" / "fig7_3_raw_return_curve.gp");
  ASSERT_TRUE(draw("a").ok());
  EXPECT_EQ(read(root_ / "a" / "fig7_3_raw_return_curve.gp"), before);
}

TEST_F(FiguresTest, LabelTextIsQuotedForGnuplot) {
  auto figs = draw("figures");
  ASSERT_TRUE(figs.ok()) << figs.status().message();
  const std::string gp = read(root_ / "figures" / "fig7_3_raw_return_curve.gp");
  EXPECT_NE(gp.find("title 'beta''s \"long\" label'"), std::string::npos) << gp;
  EXPECT_NE(gp.find("noenhanced"), std::string::npos);
}

TEST_F(FiguresTest, AMissingMetricsCsvNamesTheRunDirectory) {
  auto labels = make_runs();
  fs::remove(run_dir(1, 1) / "metrics.csv");
  auto figs = write_comparison_figures(results(), labels, (root_ / "figures").string());
  expect_error(figs.status(), run_dir(1, 1).string());
  expect_error(figs.status(), "metrics.csv");
  expect_error(figs.status(), "fig7_3_raw_return_curve");
}

TEST_F(FiguresTest, AMissingColumnNamesTheRunDirectoryAndTheColumn) {
  auto labels = make_runs("collision_rate");
  auto figs = write_comparison_figures(results(), labels, (root_ / "figures").string());
  expect_error(figs.status(), "collision_curve");
  expect_error(figs.status(), run_dir(0, 0).string());
  expect_error(figs.status(), "no column 'collision_rate'");
}

TEST_F(FiguresTest, NoScheduleColumnsNoExplorationFigure) {
  specs_[0].schedules = false;
  auto figs = draw("figures");
  ASSERT_TRUE(figs.ok()) << figs.status().message();
  ASSERT_EQ(figs.value().size(), 5u);
  EXPECT_EQ(figs.value().back().id, "collision_curve");
  EXPECT_FALSE(fs::exists(root_ / "figures" / "exploration_curriculum.gp"));
}

TEST_F(FiguresTest, AMissingGnuplotSaysHowToInstallIt) {
  FigureOptions options;
  options.gnuplot = "/nonexistent/gnuplot";
  auto figs = draw("figures", options);
  expect_error(figs.status(), "gnuplot not found (options.gnuplot = /nonexistent/gnuplot)");
  expect_error(figs.status(), "install Debian's gnuplot-nox (bash tools/setup.sh does)");
  options.gnuplot = "no-such-gnuplot-on-path";
  expect_error(draw("figures", options).status(), "gnuplot not found");
}

TEST_F(FiguresTest, AGnuplotFailureNamesTheFigureAndQuotesItsStderr) {
  const fs::path fake = root_ / "fake gnuplot";
  write(fake, "#!/bin/sh\necho \"line 3: unexpected thing in $1\" >&2\nexit 3\n");
  fs::permissions(fake, fs::perms::owner_all);
  FigureOptions options;
  options.gnuplot = fake.string();
  auto figs = draw("figures", options);
  expect_error(figs.status(), "figure fig7_1_shaped_return: gnuplot exited with status 3");
  expect_error(figs.status(), "line 3: unexpected thing in fig7_1_shaped_return.gp");
}

TEST_F(FiguresTest, SensitivityOfA2x2GridHasTwoSeriesPerKey) {
  json r;
  r["format"] = "marlflow-results";
  r["labels"] = json::array();
  const double lrs[] = {0.001, 0.01};
  const char* aggs[] = {"mean", "attention"};
  std::map<std::string, std::vector<double>> expected;  // series -> seed_means by position
  for (int a = 0; a < 2; ++a)
    for (int l = 0; l < 2; ++l) {
      json e;
      e["label"] = std::string("gacrl@lr=") + std::to_string(lrs[l]) + ",agg=" + aggs[a];
      e["reference"] = false;
      e["grid"]["lr"] = lrs[l];
      e["grid"]["aggregate"] = aggs[a];
      const double v = -40 + 3 * a + l;
      e["metrics"]["raw_return"] = metric(v, v - 1.5, v + 1.5, 3);
      e["metrics"]["landmarks_covered_tau"] = metric(0.1 * (a + l), 0.0, 0.3, 1);
      r["labels"].push_back(e);
    }
  json ref;  // a reference row without a grid is not part of the sweep
  ref["label"] = "random";
  ref["reference"] = true;
  ref["metrics"]["raw_return"] = metric(-80, -81, -79, 1);
  r["labels"].push_back(ref);
  auto figs = write_sensitivity_figures(r, {"raw_return", "landmarks_covered_tau"},
                                        (root_ / "sweep").string());
  ASSERT_TRUE(figs.ok()) << figs.status().message();
  std::vector<std::string> ids;
  for (const Figure& f : figs.value()) ids.push_back(f.id);
  EXPECT_EQ(
      ids, (std::vector<std::string>{
               "sensitivity_lr_raw_return", "sensitivity_lr_landmarks_covered_tau",
               "sensitivity_aggregate_raw_return", "sensitivity_aggregate_landmarks_covered_tau"}));
  for (const Figure& f : figs.value()) {
    SCOPED_TRACE(f.id);
    const bool lr = f.id.find("_lr_") != std::string::npos;
    if (lr)
      expect_image(f, {"aggregate=mean", "aggregate=attention", "0.001", "0.01"});
    else
      expect_image(f, {"lr=0.001", "lr=0.01", "mean", "attention"});
    EXPECT_EQ(svg_text(read(f.svg)).find("random"), std::string::npos);
    auto blocks = dat_blocks(read(root_ / "sweep" / (f.id + ".dat")));
    ASSERT_EQ(blocks.size(), 2u);  // two series
    const std::string gp = read(root_ / "sweep" / (f.id + ".gp"));
    size_t series = 0;
    for (size_t p = gp.find("with linespoints"); p != std::string::npos;
         p = gp.find("with linespoints", p + 1))
      ++series;
    EXPECT_EQ(series, 2u);
    if (f.id != "sensitivity_lr_raw_return" && f.id != "sensitivity_aggregate_raw_return") continue;
    // Series s, position x: the label with the key at its x-th value and the other at s.
    for (int s = 0; s < 2; ++s)
      for (int x = 0; x < 2; ++x) {
        const auto& row = blocks[size_t(s)][size_t(x)];
        ASSERT_EQ(row.size(), 5u);
        const int a = lr ? s : x, l = lr ? x : s;
        const double v = -40 + 3 * a + l;
        EXPECT_EQ(row[4], x);
        EXPECT_NEAR(row[0], x, 0.2);
        EXPECT_EQ(row[1], v);
        EXPECT_EQ(row[2], v - 1.5);
        EXPECT_EQ(row[3], v + 1.5);
      }
  }
  // One seed (landmarks_covered_tau here): no CI, missing in the .dat.
  auto blocks = dat_blocks(read(root_ / "sweep" / "sensitivity_lr_landmarks_covered_tau.dat"));
  EXPECT_TRUE(std::isnan(blocks[0][0][2]));
}

}  // namespace
}  // namespace mf::report
