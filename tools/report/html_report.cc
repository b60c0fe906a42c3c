// report.html and replay.html: one self-contained HTML5 file each. Everything taken from data is
// HTML-escaped; replay records are embedded as <script type="application/json"> with every "</"
// written "<\/" (and "<!--" as "\u003c!--") so no data can end the script element.
#include "tools/report/html_report.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

namespace mf::report {
namespace {

using nlohmann::ordered_json;

std::string escape(std::string_view s) {
  std::string out;
  out.reserve(s.size() + s.size() / 8);
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// JSON text for the inside of a <script> element.
std::string script_json(const ordered_json& j) {
  const std::string text = j.dump(-1, ' ', false, ordered_json::error_handler_t::replace);
  std::string out;
  out.reserve(text.size() + 16);
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '<' && i + 1 < text.size() && text[i + 1] == '/') {
      out += "<\\/";
      ++i;
    } else if (text.compare(i, 4, "<!--") == 0) {
      out += "\\u003c";
    } else {
      out += text[i];
    }
  }
  return out;
}

std::string pretty_json(const ordered_json& j) {
  return j.dump(2, ' ', false, ordered_json::error_handler_t::replace);
}

// A number for a table: values of 1000 and more without decimals, else 3 decimals.
std::string number(double v) {
  if (!std::isfinite(v)) return "—";
  char buf[64];
  if (std::fabs(v) >= 1000)
    std::snprintf(buf, sizeof buf, "%.0f", v);
  else
    std::snprintf(buf, sizeof buf, "%.3f", v);
  return buf;
}

std::string value_text(const ordered_json& j) {
  if (j.is_null()) return "—";
  if (j.is_string()) return j.get<std::string>();
  if (j.is_boolean()) return j.get<bool>() ? "yes" : "no";
  if (j.is_number_integer() || j.is_number_unsigned()) return j.dump();
  if (j.is_number_float()) return number(j.get<double>());
  return j.dump(-1, ' ', false, ordered_json::error_handler_t::replace);
}

// `j[key]` when `j` is an object holding it, else null.
const ordered_json& field(const ordered_json& j, const std::string& key) {
  static const ordered_json null;
  if (!j.is_object()) return null;
  auto it = j.find(key);
  return it == j.end() ? null : *it;
}

// JSON integers as such, other numbers by number().
std::string number_or_dash(const ordered_json& j) {
  if (j.is_number_integer() || j.is_number_unsigned()) return j.dump();
  return j.is_number() ? number(j.get<double>()) : "—";
}

struct Column {
  const char* metric;
  const char* heading;
};
constexpr Column kColumns[] = {
    {"shaped_return", "shaped return"},
    {"min_landmark_distance", "min landmark distance"},
    {"landmarks_covered", "landmarks covered"},
    {"raw_return", "raw return"},
    {"landmarks_covered_tau", "landmarks covered (τ)"},
    {"collision_rate", "collision rate"},
    {"env_steps", "env steps"},
    {"train_s", "training s"},
    {"env_steps_per_s", "env steps / s"},
};

void results_table(std::ostringstream& o, const ordered_json& results) {
  const ordered_json& labels = field(results, "labels");
  o << "<section id=\"results\">\n<h2>Results</h2>\n";
  if (!labels.is_array() || labels.empty()) {
    o << "<p class=\"mf-note\">No results.</p>\n</section>\n";
    return;
  }
  o << "<p class=\"mf-note\">Each cell: mean ± sample std over all evaluation episodes of all "
       "seeds "
       "(the per-run figures: over seeds); below it the seed count and the Student-t 95% CI of "
       "the per-seed means. — : undefined (e.g. a CI with one seed).</p>\n"
       "<div class=\"mf-scroll\"><table class=\"mf-results\">\n<thead><tr><th>label</th>";
  for (const Column& c : kColumns) o << "<th>" << escape(c.heading) << "</th>";
  o << "</tr></thead>\n<tbody>\n";
  for (const ordered_json& row : labels) {
    const bool reference = field(row, "reference").is_boolean() && row["reference"].get<bool>();
    const std::string label = value_text(field(row, "label"));
    o << "<tr" << (reference ? " class=\"mf-ref\"" : "") << "><th scope=\"row\">" << escape(label);
    if (reference) o << " <span class=\"mf-badge\">reference</span>";
    const ordered_json& pipeline = field(row, "pipeline");
    if (pipeline.is_string() && pipeline.get<std::string>() != label)
      o << "<span class=\"mf-sub\">" << escape(pipeline.get<std::string>()) << "</span>";
    o << "</th>";
    const ordered_json& metrics = field(row, "metrics");
    for (const Column& c : kColumns) {
      const ordered_json& m = field(metrics, c.metric);
      if (!m.is_object()) {
        o << "<td>—</td>";
        continue;
      }
      const ordered_json& seeds = field(m, "seeds").is_null() ? field(m, "n") : field(m, "seeds");
      o << "<td><span class=\"mf-ms\">" << number_or_dash(field(m, "mean")) << " ± "
        << number_or_dash(field(m, "std")) << "</span><span class=\"mf-sub\">"
        << escape(value_text(seeds)) << (seeds == 1 ? " seed" : " seeds") << " · CI ["
        << number_or_dash(field(m, "ci95_low")) << ", " << number_or_dash(field(m, "ci95_high"))
        << "]</span></td>";
    }
    o << "</tr>\n";
  }
  o << "</tbody>\n</table></div>\n</section>\n";
}

std::string read_file(const std::string& path, bool* ok) {
  std::ifstream f(path, std::ios::binary);
  *ok = static_cast<bool>(f);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Every id="X" / id='X' of `svg` becomes PREFIX-X, and every reference to it (href="#X",
// url(#X)) follows, so figures inlined side by side keep their own definitions.
std::string prefix_ids(const std::string& svg, const std::string& prefix) {
  std::string out;
  out.reserve(svg.size() + 256);
  for (size_t i = 0; i < svg.size();) {
    auto starts = [&](const char* s) { return svg.compare(i, std::strlen(s), s) == 0; };
    const bool word_start = i == 0 || svg[i - 1] == ' ' || svg[i - 1] == '\t' ||
                            svg[i - 1] == '\n' || svg[i - 1] == '\r';
    if (word_start && (starts("id=\"") || starts("id='"))) {
      out.append(svg, i, 4);
      out += prefix + "-";
      i += 4;
    } else if (starts("href=\"#") || starts("href='#")) {
      out.append(svg, i, 7);
      out += prefix + "-";
      i += 7;
    } else if (starts("url(#")) {
      out += "url(#" + prefix + "-";
      i += 5;
    } else {
      out += svg[i++];
    }
  }
  return out;
}

// The <svg> element of an SVG file: the XML prolog, DOCTYPE and anything else before <svg cut.
Result<std::string> inline_svg(const Figure& fig) {
  bool ok = false;
  std::string text = read_file(fig.svg, &ok);
  if (!ok) return Status::error(fig.svg + ": cannot read (figure '" + fig.id + "')");
  const size_t start = text.find("<svg");
  const size_t end = text.rfind("</svg>");
  if (start == std::string::npos || end == std::string::npos || end < start)
    return Status::error(fig.svg + ": no <svg> element (figure '" + fig.id + "')");
  text = text.substr(start, end + 6 - start);
  std::string prefix = "mf-fig-";
  for (char c : fig.id)
    prefix += (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-') ? c : '_';
  return prefix_ids(text, prefix);
}

constexpr const char* kManifestFacts[] = {"marlflow_revision", "dirty",       "compiler",
                                          "compiler_version",  "cxx_flags",   "build_type",
                                          "cpu_model",         "simd_target", "hardware_threads",
                                          "threads",           "hostname"};
constexpr const char* kSummaryFacts[] = {"env_steps", "train_s", "env_steps_per_s",
                                         "gradient_steps"};

void runs_section(std::ostringstream& o, const std::vector<LabelRuns>& labels) {
  o << "<section id=\"runs\">\n<h2>Runs</h2>\n";
  // One collapsed block per label: the facts of every seed are there, but a comparison of many
  // seeds stays one screen long until a reader opens a label.
  for (const LabelRuns& l : labels) {
    o << "<details class=\"mf-label\">\n<summary><h3>" << escape(l.label);
    if (l.reference) o << " <span class=\"mf-badge\">reference</span>";
    if (!l.pipeline.empty() && l.pipeline != l.label)
      o << " <span class=\"mf-sub\">pipeline " << escape(l.pipeline) << "</span>";
    o << " <span class=\"mf-sub\">" << l.runs.size() << " run" << (l.runs.size() == 1 ? "" : "s")
      << "</span></h3></summary>\n";
    if (l.runs.empty()) o << "<p class=\"mf-note\">No runs.</p>\n";
    for (const RunRecord& r : l.runs) {
      o << "<div class=\"mf-run\">\n<h4>seed " << r.seed << " <code>" << escape(r.dir)
        << "</code></h4>\n<table class=\"mf-facts\">\n";
      for (const char* k : kManifestFacts)
        o << "<tr><th>" << k << "</th><td>" << escape(value_text(field(r.manifest, k)))
          << "</td></tr>\n";
      for (const char* k : kSummaryFacts)
        o << "<tr><th>" << k << "</th><td>" << escape(value_text(field(r.summary, k)))
          << "</td></tr>\n";
      o << "</table>\n<details><summary>pipeline";
      const ordered_json& name = field(r.pipeline, "pipeline");
      if (name.is_string()) o << " " << escape(name.get<std::string>());
      o << " (JSON)</summary><pre class=\"mf-json\">" << escape(pretty_json(r.pipeline))
        << "</pre></details>\n</div>\n";
    }
    o << "</details>\n";
  }
  o << "</section>\n";
}

// Reports uncaught errors and rejections into #mf-errors (and keeps the console's report).
constexpr const char* kErrorScript = R"js(<script>
(function () {
  function report(message) {
    var pre = document.getElementById("mf-errors");
    if (pre) pre.textContent += message + "\n";
  }
  window.mfReportError = report;
  window.onerror = function (message, source, line) {
    report(String(message) + (line ? " (line " + line + ")" : ""));
    return false;
  };
  window.addEventListener("unhandledrejection", function (event) {
    var r = event.reason;
    report("unhandled rejection: " + (r && r.message ? r.message : String(r)));
  });
})();
</script>
)js";

void page_start(std::ostringstream& o, const std::string& title) {
  o << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
       "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>"
    << escape(title) << "</title>\n<style>\n"
    << asset("report.css") << "\n</style>\n</head>\n<body>\n<pre id=\"mf-errors\" hidden></pre>\n"
    << kErrorScript << "<header><h1>" << escape(title) << "</h1></header>\n<main>\n";
}

void replays_section(std::ostringstream& o, const std::vector<Replay>& replays) {
  if (replays.empty()) return;
  o << "<section id=\"replays\">\n<h2>Replays</h2>\n";
  for (size_t i = 0; i < replays.size(); ++i) {
    const Replay& r = replays[i];
    const std::string data_id = "mf-replay-data-" + std::to_string(i);
    o << "<div class=\"mf-replay\">\n<h3>" << escape(r.label) << " <span class=\"mf-sub\">seed "
      << r.seed;
    const ordered_json& ckpt = field(r.record, "checkpoint");
    if (ckpt.is_string()) o << " · " << escape(ckpt.get<std::string>());
    const ordered_json& tag = field(r.record, "tag");
    if (tag.is_string()) o << " · tag " << escape(tag.get<std::string>());
    o << "</span></h3>\n<div class=\"mf-player\" id=\"mf-player-" << i << "\" data-frame=\"0\""
      << " data-replay=\"" << data_id << "\"><noscript>The replay player needs JavaScript."
      << "</noscript></div>\n<script type=\"application/json\" id=\"" << data_id << "\">"
      << script_json(r.record) << "</script>\n</div>\n";
  }
  o << "</section>\n";
}

void page_end(std::ostringstream& o, bool player) {
  o << "</main>\n<footer>Written by marlflow. Self-contained: nothing is fetched.</footer>\n";
  if (player) o << "<script>\n" << asset("player.js") << "\n</script>\n";
  o << "</body>\n</html>\n";
}

}  // namespace

Result<std::string> render_report_html(const HtmlReportInputs& inputs) {
  std::ostringstream o;
  page_start(o, inputs.title);
  const ordered_json& experiment = field(inputs.results, "experiment");
  if (experiment.is_string())
    o << "<p class=\"mf-note\">Experiment <b>" << escape(experiment.get<std::string>())
      << "</b>.</p>\n";
  o << "<nav><a href=\"#results\">Results</a>";
  if (!inputs.figures.empty()) o << " · <a href=\"#figures\">Figures</a>";
  if (!inputs.replays.empty()) o << " · <a href=\"#replays\">Replays</a>";
  if (!inputs.labels.empty()) o << " · <a href=\"#runs\">Runs</a>";
  o << "</nav>\n";
  results_table(o, inputs.results);
  if (!inputs.figures.empty()) {
    o << "<section id=\"figures\">\n<h2>Figures</h2>\n";
    for (const Figure& f : inputs.figures) {
      auto svg = inline_svg(f);
      if (!svg.ok()) return svg.status();
      o << "<figure class=\"mf-figure\" id=\"" << escape(f.id) << "\">\n<h3>" << escape(f.title)
        << "</h3>\n"
        << svg.value() << "\n<figcaption>" << escape(f.caption) << "</figcaption>\n</figure>\n";
    }
    o << "</section>\n";
  }
  replays_section(o, inputs.replays);
  if (!inputs.labels.empty()) runs_section(o, inputs.labels);
  page_end(o, !inputs.replays.empty());
  return o.str();
}

std::string render_replay_html(const std::string& title, const std::vector<Replay>& replays) {
  std::ostringstream o;
  page_start(o, title);
  if (replays.empty()) o << "<p class=\"mf-note\">No replays.</p>\n";
  replays_section(o, replays);
  page_end(o, !replays.empty());
  return o.str();
}

}  // namespace mf::report
