// marlflow eval RUN_DIR [--episodes N] [--threads T] [--set PATH=VALUE]... [--tag TAG] [--json]:
// the evaluation protocol (tools/train/evaluator.h) on a run directory's newest checkpoint;
// prints the metric table and writes the run directory's eval.csv and eval.json atomically
// (train::RunDirectory). --set changes the trained pipeline before the evaluation pipeline is
// derived from it (e.g. resources.env.params.agents=6: a policy trained at N = 3 evaluated at
// N = 6 without retraining); such an evaluation needs --tag, and goes to eval-TAG.csv / .json.
// --record K writes the first K episodes step by step to eval-record.json (eval-TAG-record.json).
#include <iostream>

#include "tools/marlflow/commands.h"
#include "tools/train/checkpoint.h"
#include "tools/train/evaluator.h"
#include "tools/train/run_dir.h"

namespace mf::cli {

namespace {

[[noreturn]] void fail(const std::string& message) {
  std::cerr << "error: " << message << "\n";
  throw Exit{1};
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto episodes = std::make_shared<int>(0);
  auto threads = std::make_shared<std::optional<int>>();
  auto json = std::make_shared<bool>(false);
  auto sets = std::make_shared<std::vector<std::string>>();
  auto tag = std::make_shared<std::string>();
  auto record = std::make_shared<int>(0);
  CLI::App* cmd = app.add_subcommand(
      "eval", "evaluate a run directory's newest checkpoint (greedy, final curriculum values)");
  cmd->add_option("run_dir", *dir, "run directory written by marlflow train")->required();
  cmd->add_option("--episodes", *episodes,
                  "evaluation episodes (default: the pipeline's evaluation.episodes)")
      ->check(CLI::Range(1, 10000000));
  cmd->add_option("--threads", *threads, "executor threads")->check(CLI::Range(1, 256));
  cmd->add_flag("--json", *json, "print the results as one JSON line instead of the table");
  cmd->add_option("--set", *sets,
                  "override a value of the trained pipeline before evaluating: dotted.path=value "
                  "(JSON, else string); repeatable; needs --tag");
  cmd->add_option("--tag", *tag,
                  "write eval-TAG.csv and eval-TAG.json instead of eval.csv / eval.json");
  cmd->add_option("--record", *record,
                  "also write the first K episodes step by step (positions, actions, and for "
                  "GACRL edges and message symbols) to eval-record.json (eval-TAG-record.json)")
      ->check(CLI::Range(1, 100000));
  cmd->callback([dir, episodes, threads, json, sets, tag, record] {
    using train::RunFile;
    auto opened = train::RunDirectory::open(*dir);
    if (!opened.ok()) fail(opened.status().message());
    const train::RunDirectory& run = opened.value();
    if (!tag->empty())
      if (std::string e = train::RunDirectory::check_tag(*tag); !e.empty())
        fail("--tag '" + *tag + "': " + e);
    if (!sets->empty() && tag->empty())
      fail(
          "--set changes the evaluated setting: give it a --tag, so the result goes to "
          "eval-TAG.csv beside (never over) the run's eval.csv");
    PipelineArgs pa;
    pa.file = run.trained_pipeline_file();
    pa.sets = *sets;
    LoadResult r = load_pipeline(pa);
    if (!r.ok()) throw Exit{1};
    std::string ckpt;
    auto state = run.read_latest_checkpoint(&ckpt);
    if (!state.ok()) fail(state.status().message());
    train::EvalOptions eo;
    eo.episodes = *episodes;
    eo.threads = *threads;
    eo.record = *record;
    eo.load_plugin = plugin_loader();
    auto ev = train::Evaluator::create(*r.pipeline, registry(), eo);
    if (!ev.ok()) fail(ev.status().message());
    auto res = ev.value()->evaluate(state.value());
    if (!res.ok()) fail(res.status().message());
    nlohmann::ordered_json j = train::eval_json(res.value());
    j["pipeline"] = r.pipeline->name;
    j["checkpoint"] = ckpt;
    j["seed"] = ev.value()->pipeline().seed;
    if (!tag->empty()) {
      j["tag"] = *tag;
      j["set"] = *sets;
    }
    const std::string csv = run.eval_file(RunFile::kEvalCsv, *tag),
                      js = run.eval_file(RunFile::kEvalJson, *tag);
    Status written = train::write_file_atomic(csv, train::eval_csv(res.value()));
    if (written.ok()) written = train::write_file_atomic(js, train::json_file_text(j));
    std::string rec;
    if (written.ok() && *record > 0) {
      rec = run.path() + "/eval" + (tag->empty() ? "" : "-" + *tag) + "-record.json";
      nlohmann::ordered_json out = {{"pipeline", r.pipeline->name}, {"checkpoint", ckpt}};
      if (!tag->empty()) out["tag"] = *tag;
      for (const auto& [k, v] : res.value().record.items()) out[k] = v;
      written = train::write_file_atomic(  // compact: a recording is large
          rec, out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n");
    }
    if (!written.ok()) fail(written.message());
    if (*json) {
      std::cout << j.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace) << "\n";
    } else {
      std::cout << "evaluation of " << ckpt << " (" << r.pipeline->name << ", "
                << res.value().episodes.size() << " episodes, " << res.value().seconds << " s):\n"
                << train::format_eval_table(res.value(), r.pipeline->name) << "wrote " << csv
                << " and " << js << (rec.empty() ? "" : " and " + rec) << "\n";
    }
  });
}

}  // namespace mf::cli
