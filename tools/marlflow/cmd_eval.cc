// marlflow eval RUN_DIR [--episodes N] [--threads T] [--json]: the evaluation protocol
// (tools/train/evaluator.h) on a run directory's newest checkpoint; prints the metric table and
// writes RUN_DIR/eval.csv and RUN_DIR/eval.json atomically.
#include <filesystem>
#include <iostream>

#include "tools/marlflow/commands.h"
#include "tools/train/evaluator.h"
#include "tools/train/run_dir.h"

namespace mf::cli {

void add_eval_command(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto episodes = std::make_shared<int>(0);
  auto threads = std::make_shared<std::optional<int>>();
  auto json = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand(
      "eval", "evaluate a run directory's newest checkpoint (greedy, final curriculum values)");
  cmd->add_option("run_dir", *dir, "run directory written by marlflow train")->required();
  cmd->add_option("--episodes", *episodes,
                  "evaluation episodes (default: the pipeline's evaluation.episodes)")
      ->check(CLI::Range(1, 10000000));
  cmd->add_option("--threads", *threads, "executor threads")->check(CLI::Range(1, 256));
  cmd->add_flag("--json", *json, "print the results as one JSON line instead of the table");
  cmd->callback([dir, episodes, threads, json] {
    namespace fs = std::filesystem;
    const fs::path run(*dir);
    fs::path file = run / "pipeline_final.json";
    if (!fs::exists(file)) file = run / "pipeline.json";
    if (!fs::exists(file)) {
      std::cerr << "error: " << *dir << " holds neither pipeline_final.json nor pipeline.json\n";
      throw Exit{1};
    }
    PipelineArgs pa;
    pa.file = file.string();
    LoadResult r = load_pipeline(pa);
    if (!r.ok()) throw Exit{1};
    auto ckpt = train::latest_checkpoint(*dir);
    if (!ckpt.ok()) {
      std::cerr << "error: " << ckpt.status().message() << "\n";
      throw Exit{1};
    }
    auto state = train::read_checkpoint(ckpt.value());
    if (!state.ok()) {
      std::cerr << "error: " << ckpt.value() << ": " << state.status().message() << "\n";
      throw Exit{1};
    }
    train::EvalOptions eo;
    eo.episodes = *episodes;
    eo.threads = *threads;
    eo.load_plugin = plugin_loader();
    auto ev = train::Evaluator::create(*r.pipeline, registry(), eo);
    if (!ev.ok()) {
      std::cerr << "error: " << ev.status().message() << "\n";
      throw Exit{1};
    }
    auto res = ev.value()->evaluate(state.value());
    if (!res.ok()) {
      std::cerr << "error: " << res.status().message() << "\n";
      throw Exit{1};
    }
    nlohmann::ordered_json j = train::eval_json(res.value());
    j["pipeline"] = r.pipeline->name;
    j["checkpoint"] = ckpt.value();
    j["seed"] = ev.value()->pipeline().seed;
    for (const auto& [name, text] :
         {std::pair<std::string, std::string>{"eval.csv", train::eval_csv(res.value())},
          std::pair<std::string, std::string>{"eval.json", j.dump(2) + "\n"}}) {
      Status s = train::write_text_atomic((run / name).string(), text);
      if (!s.ok()) {
        std::cerr << "error: " << s.message() << "\n";
        throw Exit{1};
      }
    }
    if (*json) {
      std::cout << j.dump() << "\n";
    } else {
      std::cout << "evaluation of " << ckpt.value() << " (" << r.pipeline->name << ", "
                << res.value().episodes.size() << " episodes, " << res.value().seconds << " s):\n"
                << train::format_eval_table(res.value(), r.pipeline->name) << "wrote "
                << (run / "eval.csv").string() << " and " << (run / "eval.json").string() << "\n";
    }
  });
}

}  // namespace mf::cli
