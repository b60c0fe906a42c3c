// marlflow env check CASE.json... [--json] [--batch]: replay simple_spread_v3 golden cases.
#include <iostream>

#include "operators/env/golden.h"
#include "tools/marlflow/commands.h"

namespace mf::cli {

void add_env_command(CLI::App& app) {
  CLI::App* env = app.add_subcommand("env", "simple_spread_v3 environment tools");
  env->require_subcommand(1);
  auto files = std::make_shared<std::vector<std::string>>();
  auto json = std::make_shared<bool>(false);
  auto batch = std::make_shared<bool>(false);
  CLI::App* check = env->add_subcommand(
      "check", "replay golden trajectories; report the largest deviation per field");
  check->add_option("cases", *files, "golden case files (format simple_spread_v3-golden/1)")
      ->required()
      ->check(CLI::ExistingFile);
  check->add_flag("--json", *json, "print one JSON report instead of text");
  check->add_flag("--batch", *batch,
                  "step cases with the same N and length together in one vectorised env");
  check->callback([files, json, batch] {
    const int code = env::run_env_check(*files, *json, *batch, std::cout, std::cerr);
    if (code != 0) throw Exit{code};
  });
}

}  // namespace mf::cli
