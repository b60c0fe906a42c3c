// CLI smoke tests: run the built marlflow binary.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct Out {
  int code;
  std::string text;
};

// `env`: assignments for the shell to put before the binary, e.g. "MF_SIMD=sse4 ".
Out run(const std::string& args, const std::string& env = "") {
  std::string cmd = env + std::string(MF_BINARY_DIR) + "/tools/marlflow " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return {-1, ""};
  std::string text;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) text.append(buf.data(), n);
  int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, text};
}

const std::string kDemo = MF_SOURCE_DIR "/pipelines/demo.json";

TEST(Cli, ValidateAcceptsDemo) {
  Out o = run("validate " + kDemo);
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("ok: pipeline 'demo'"), std::string::npos) << o.text;
}

TEST(Cli, ValidateReportsEveryProblemWithPointer) {
  Out o = run("validate " + kDemo +
              " --set graphs.step.0.op=core.nose --set resources.acc.params.rows=0");
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.text.find("/graphs/step/0/op: node 'noise': unknown operator 'core.nose'"),
            std::string::npos)
      << o.text;
  EXPECT_NE(o.text.find("/resources/acc/params/rows"), std::string::npos) << o.text;
}

// The PPO actor declares its `env` parameter as a dependency on an environment: naming a
// resource that does not exist fails validation, with the pointer, before anything runs.
TEST(Cli, ValidateRefusesAnActorWhoseEnvIsMissing) {
  Out o =
      run("validate " MF_SOURCE_DIR "/pipelines/mappo.json --set resources.actor.params.env=enb");
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("/resources/actor/params/env: parameter 'env' of resource 'actor' names "
                        "'enb', which is not a resource of the pipeline"),
            std::string::npos)
      << o.text;
}

TEST(Cli, ValidateCanonicalPrintsDefaults) {
  Out o = run("validate " + kDemo + " --canonical --seed 3");
  ASSERT_EQ(o.code, 0) << o.text;
  auto j = nlohmann::json::parse(o.text);
  EXPECT_EQ(j["seed"], 3);
  EXPECT_EQ(j["graphs"]["step"][2]["params"]["factor"], 2.0);
  EXPECT_EQ(j["graphs"]["report"][3]["params"]["step"], 1.0);
}

TEST(Cli, RunPrintsPerNodeTableAndWritesTrace) {
  const std::string trace = std::string(MF_BINARY_DIR) + "/cli_test_trace.json";
  Out o = run("run " + kDemo + " --threads 2 --trace " + trace);
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_NE(o.text.find("mean_us"), std::string::npos);
  EXPECT_NE(o.text.find("running"), std::string::npos);
  std::ifstream f(trace);
  std::stringstream ss;
  ss << f.rdbuf();
  auto j = nlohmann::json::parse(ss.str());
  ASSERT_FALSE(j["traceEvents"].empty());
  EXPECT_EQ(j["traceEvents"][0]["ph"], "X");
}

TEST(Cli, RunFailsOnInvalidPipeline) {
  Out o = run("run " + kDemo + " --set threads=0");
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.text.find("/threads"), std::string::npos) << o.text;
}

TEST(Cli, GraphDotListsNodesAndDelayedEdges) {
  Out o = run("graph " + kDemo + " --dot");
  ASSERT_EQ(o.code, 0) << o.text;
  EXPECT_EQ(o.text.rfind("digraph", 0), 0u);
  EXPECT_NE(o.text.find("style=dashed"), std::string::npos);
}

TEST(Cli, OpsListsCoreOperatorsAndMarkdown) {
  Out o = run("ops core.scale");
  ASSERT_EQ(o.code, 0);
  EXPECT_NE(o.text.find("param factor"), std::string::npos) << o.text;
  Out md = run("ops --markdown");
  ASSERT_EQ(md.code, 0);
  EXPECT_NE(md.text.find("### `core.sum_rows`"), std::string::npos);
  EXPECT_EQ(run("ops core.nope").code, 1);
}

TEST(Cli, SchemaIsJson) {
  Out o = run("schema");
  ASSERT_EQ(o.code, 0);
  auto j = nlohmann::json::parse(o.text);
  EXPECT_EQ(j["title"], "marlflow pipeline");
}

TEST(Cli, BenchExecutorEndsWithJsonLine) {
  Out o = run("bench executor --threads 2 --runs 200 --json");
  ASSERT_EQ(o.code, 0) << o.text;
  auto last = o.text.substr(o.text.rfind('{'));
  auto j = nlohmann::json::parse(last);
  EXPECT_EQ(j["bench"], "executor");
  EXPECT_EQ(j["threads"], 2);
  EXPECT_EQ(j["nodes"], 10);
  EXPECT_GT(j["runs_per_s"].get<double>(), 0.0);
}

// The last line's keys, in order (scripts parse them; the workloads live in bench/).
std::vector<std::string> last_line_keys(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  auto j = nlohmann::ordered_json::parse(t.substr(t.rfind('\n') + 1));
  std::vector<std::string> keys;
  for (const auto& item : j.items()) keys.push_back(item.key());
  return keys;
}

TEST(Cli, BenchEnvAndNnEndWithTheirJsonLines) {
  Out env = run("bench env --envs 64 --threads 2 --seconds 0.05 --json");
  ASSERT_EQ(env.code, 0) << env.text;
  EXPECT_EQ(last_line_keys(env.text),
            (std::vector<std::string>{"bench", "agents", "envs", "threads", "env_steps_per_s"}));
  Out nn = run("bench nn --repeats 1 --json");
  ASSERT_EQ(nn.code, 0) << nn.text;
  EXPECT_EQ(last_line_keys(nn.text),
            (std::vector<std::string>{"bench", "simd_target", "mlp_step_us_b192",
                                      "mlp_step_us_b1200", "mlp_forward_us_b96", "fma_peak_gmac_s",
                                      "mlp_step_floor_us_b192", "mlp_step_floor_us_b1200"}));
  // The floors are the step's multiply-adds (15,552 per row) at the probed peak, within 1 % (the
  // printed rounding of a slow target's peak).
  const std::string line = nn.text.substr(nn.text.rfind('{'));
  const auto j = nlohmann::json::parse(line);
  const double peak = j["fma_peak_gmac_s"].get<double>();
  ASSERT_GT(peak, 0.0) << line;
  for (const int rows : {192, 1200}) {
    const double floor_us = rows * 15552 / peak * 1e-3;
    EXPECT_NEAR(j["mlp_step_floor_us_b" + std::to_string(rows)].get<double>(), floor_us,
                0.01 * floor_us)
        << line;
  }
}

// The SIMD targets `marlflow --version` lists ("SIMD kernels: BEST (available: A, B, ...)").
std::vector<std::string> simd_targets_of_version() {
  const std::string text = run("--version").text;
  const std::string from = "(available: ";
  const size_t a = text.find(from), b = text.find(')', a);
  std::vector<std::string> names;
  if (a == std::string::npos || b == std::string::npos) return names;
  std::stringstream list(text.substr(a + from.size(), b - a - from.size()));
  for (std::string n; std::getline(list, n, ',');) names.push_back(n.substr(n[0] == ' ' ? 1 : 0));
  return names;
}

// --version names the chosen SIMD target and the available ones; --simd (or MF_SIMD) runs the
// kernels on another, which the run's manifest records; one that is not available is refused.
TEST(Cli, VersionNamesTheSimdTargetAndSimdForcesAnother) {
  const Out v = run("--version");
  ASSERT_EQ(v.code, 0) << v.text;
  EXPECT_NE(v.text.find("marlflow "), std::string::npos) << v.text;
  const std::vector<std::string> targets = simd_targets_of_version();
  ASSERT_FALSE(targets.empty()) << v.text;
  EXPECT_NE(v.text.find("SIMD kernels: " + targets[0] + " (available: "), std::string::npos)
      << v.text;
  // --simd before --version, or MF_SIMD: the version names the restricted target.
  for (const Out& restricted : {run("--simd " + targets.back() + " --version"),
                                run("--version", "MF_SIMD=" + targets.back() + " ")}) {
    ASSERT_EQ(restricted.code, 0) << restricted.text;
    EXPECT_NE(restricted.text.find("SIMD kernels: " + targets.back() + " (restricted; available: "),
              std::string::npos)
        << restricted.text;
  }
  const Out bad_env = run("--version", "MF_SIMD=avx9000 ");
  EXPECT_EQ(bad_env.code, 1) << bad_env.text;
  EXPECT_NE(bad_env.text.find("MF_SIMD: SIMD target 'avx9000' is not available"), std::string::npos)
      << bad_env.text;
  const std::string smoke = MF_SOURCE_DIR "/pipelines/mappo_smoke.json";
  for (const std::string& how : {std::string("--simd "), std::string("env MF_SIMD=")}) {
    const std::string& want = targets.back();  // the least target: the farthest from the default
    const std::string out = ::testing::TempDir() + "mf_cli_simd_run";
    std::filesystem::remove_all(out);
    const std::string cmd =
        how == "--simd " ? "--simd " + want + " train " + smoke : "train " + smoke;
    const std::string prefix = how == "--simd " ? "" : "MF_SIMD=" + want + " ";
    const std::string full = std::string(MF_BINARY_DIR) + "/tools/marlflow " + cmd +
                             " --quiet --no-eval --out " + out + " 2>&1";
    ASSERT_EQ(std::system((prefix + full).c_str()), 0) << prefix + full;
    std::ifstream f(out + "/manifest.json");
    const auto m = nlohmann::json::parse(f);
    EXPECT_EQ(m.at("simd_target"), want) << how;
    EXPECT_EQ(m.at("simd_available").get<std::vector<std::string>>(), targets) << how;
  }
  const Out bad = run("--simd avx9000 validate " + kDemo);
  EXPECT_EQ(bad.code, 1) << bad.text;
  EXPECT_NE(bad.text.find("SIMD target 'avx9000' is not available here (best, " + targets[0]),
            std::string::npos)
      << bad.text;
}

}  // namespace

namespace {

// Issue 13 row 16: CLI11's own exit codes (105 a failed check, 106 a missing argument, 109 an
// extra one) and env check's 2 contradicted docs/cli.md's "1 on any problem".
TEST(Cli, EveryCommandLineProblemExitsWithOne) {
  for (const std::string& args :
       {std::string("validate"), "validate " + kDemo + " --bogus",
        "validate " + kDemo + " --seed abc", std::string("nosuch"),
        std::string("env check /nonexistent.json"), "train " + kDemo + " --checkpoint-every -1"}) {
    Out o = run(args);
    EXPECT_EQ(o.code, 1) << args << "\n" << o.text;
  }
  EXPECT_EQ(run("--help").code, 0);
  EXPECT_EQ(run("validate --help").code, 0);
}

// Issue 13 row 15: envs = 2^20 with 64 agents passed validation and failed only at open, after
// the run directory was made; the memory estimate refuses it, naming the largest tensors and
// the sizes (E = envs, N = agents) that make them large.
TEST(Cli, ValidateRefusesAPipelineAboveTheMemoryLimit) {
  const std::string big = "validate " MF_SOURCE_DIR
                          "/pipelines/mappo.json --set resources.env.params.envs=1048576 --set "
                          "resources.env.params.agents=64";
  Out o = run(big + " --max-memory 64GB");
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("the pipeline's tensors and resources need an estimated"),
            std::string::npos)
      << o.text;
  EXPECT_NE(o.text.find("more than the memory limit of 64.0 GiB"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("E = 1048576"), std::string::npos) << o.text;
  EXPECT_NE(o.text.find("N = 64"), std::string::npos) << o.text;
  // The default limit is the machine's available memory: far below what this needs.
  o = run(big);
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("the pipeline's tensors and resources need an estimated"),
            std::string::npos)
      << o.text;
  // A small limit refuses even the demo; a bad value is a command-line problem.
  EXPECT_EQ(run("validate " + kDemo + " --max-memory 1kB").code, 1);
  EXPECT_EQ(run("validate " + kDemo + " --max-memory lots").code, 1);
  EXPECT_EQ(run("validate " + kDemo + " --max-memory 1GB").code, 0);
}

// Issue 13 item 2: the estimate counts what resources hold, not only the graphs' tensors, and the
// evaluation runtime beside the trained one. Episodes of 10^6 steps leave every graph tensor
// small (one step of 64 envs) but make MAPPO's rollout, which keeps every step, 62 GiB; a QMIX
// replay of 10^9 transitions is 230 GiB; 10^6 evaluation envs at once do not fit beside a smoke
// pipeline that fits alone. Networks count their parameters, gradients and optimiser state
// (and QMIX's target copies): 16 hidden layers of 4096 units are 3.8 GiB for a PPO or GACRL
// network, 5.6 GiB for QMIX's. Each is refused at its place, naming what is large; the same
// pipelines with a small value pass.
TEST(Cli, ValidateCountsTheMemoryOfResourcesAndOfTheEvaluation) {
  struct Case {
    std::string args;  // ends with the parameter that makes it large
    std::string large, small;
    std::string pointer, names;
  };
  const std::string dir = MF_SOURCE_DIR "/pipelines/";
  const std::vector<Case> cases = {
      {dir + "mappo.json --max-memory 8GB --set resources.env.params.envs=64 --set "
             "resources.env.params.max_cycles=",
       "1000000", "1000", "/resources/rollout",
       "resource 'rollout' rollout (T = 1000000, E = 64, N = 3)"},
      {dir + "qmix.json --max-memory 8GB --set resources.replay.params.capacity=", "1000000000",
       "10000", "/resources/replay", "resource 'replay' replay (13333333 episodes, T = 75, N = 3"},
      {dir + "mappo_smoke.json --max-memory 512MB --set evaluation.episodes=10000000 --set "
             "evaluation.max_envs=",
       "1000000", "100", "/evaluation", "the evaluation runtime needs an estimated"},
      {dir + "mappo.json --max-memory 1GB --set resources.actor.params.layers=16 --set "
             "resources.actor.params.hidden=",
       "4096", "64", "/resources/actor",
       "resource 'actor' actor network (hidden 4096 x 16 layers): parameters, gradients, "
       "optimiser state: 3.8 GiB"},
      {dir + "ippo.json --max-memory 1GB --set resources.critic.params.layers=16 --set "
             "resources.critic.params.hidden=",
       "4096", "64", "/resources/critic",
       "resource 'critic' critic network (hidden 4096 x 16 layers): parameters, gradients, "
       "optimiser state: 3.8 GiB"},
      {dir + "qmix.json --max-memory 1GB --set resources.learner.params.layers=16 --set "
             "resources.learner.params.hidden=",
       "4096", "64", "/resources/learner",
       "resource 'learner' agent and mixer networks with their target copies (mlp agent, hidden "
       "4096, embed 32, hypernet_hidden 64): parameters, gradients, optimiser state: 5.6 GiB"},
      {dir + "gacrl.json --max-memory 1GB --set resources.actor.params.layers=16 --set "
             "resources.actor.params.hidden=",
       "4096", "64", "/resources/actor",
       "resource 'actor' actor network (hidden 4096 x 16 layers, latent 16, message_dim 16): "
       "parameters, gradients, optimiser state: 3.8 GiB"},
      {dir + "gacrl.json --max-memory 1GB --set resources.critic.params.layers=16 --set "
             "resources.critic.params.hidden=",
       "4096", "64", "/resources/critic",
       "resource 'critic' critic network (hidden 4096 x 16 layers, embed 64): parameters, "
       "gradients, optimiser state: 3.8 GiB"},
  };
  for (const Case& c : cases) {
    Out o = run("validate " + c.args + c.large);
    EXPECT_EQ(o.code, 1) << o.text;
    EXPECT_NE(o.text.find(c.pointer + ": "), std::string::npos) << o.text;
    EXPECT_NE(o.text.find(c.names), std::string::npos) << o.text;
    EXPECT_NE(o.text.find("more than the memory limit of"), std::string::npos) << o.text;
    o = run("validate " + c.args + c.small);
    EXPECT_EQ(o.code, 0) << c.args << c.small << "\n" << o.text;
  }
}

// Issue 13 row 3: `train` aborted on a --set value that is not UTF-8 (plain `validate` said ok);
// it is refused like any bad override, before the run directory is made.
// The SHA-256 of a file, by coreutils' sha256sum.
std::string sha256_of(const std::string& path) {
  FILE* p = popen(("sha256sum '" + path + "'").c_str(), "r");
  if (p == nullptr) return "";
  std::array<char, 65> hex{};
  const size_t n = fread(hex.data(), 1, 64, p);
  pclose(p);
  return std::string(hex.data(), n);
}

// The numbers themselves, pinned: metrics.csv of mappo_smoke and ippo_smoke, seed 1, byte for
// byte. Every SIMD target of a build computes the same bits (PpoSmoke.*OnEverySimdTarget), and
// builds for AVX2 and for AVX-512 agree (docs/performance.md), so these hashes hold on every
// x86-64 machine with FMA; a machine, compiler or change that moves any number fails here. A
// change that means to move numbers updates the pins and says so.
TEST(Cli, SmokeTrainingGivesThePinnedBytesOnEveryMachine) {
  const std::vector<std::pair<std::string, std::string>> pins = {
      {"mappo_smoke", "311007f607004ad37b227492d1031312c83560f69e247d6c24beccc7a341ea77"},
      {"ippo_smoke", "11a0ce3f68f5f97e49c0fb5a8c345bcb8ffaa61c7f4b095264b103310d5dd8cb"}};
  for (const auto& [pipeline, sha] : pins) {
    const std::string out = ::testing::TempDir() + "mf_cli_pinned_" + pipeline;
    std::filesystem::remove_all(out);
    const Out o = run("train " MF_SOURCE_DIR "/pipelines/" + pipeline +
                      ".json --seed 1 --quiet --no-eval --out " + out);
    ASSERT_EQ(o.code, 0) << o.text;
    EXPECT_EQ(sha256_of(out + "/metrics.csv"), sha)
        << pipeline << ": metrics.csv moved (" << run("--version").text << ")";
  }
}

TEST(Cli, TrainRefusesASetValueThatIsNotUtf8BeforeMakingTheRunDirectory) {
  const std::string out = ::testing::TempDir() + "mf_cli_utf8_run";
  std::filesystem::remove_all(out);
  // printf writes the byte 0xff: the test's own source stays UTF-8.
  Out o = run("train " MF_SOURCE_DIR "/pipelines/mappo_smoke.json --quiet --no-eval --out " + out +
              " --set \"$(printf 'description=caf\\377')\"");
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("cannot apply --set description=caf\xef\xbf\xbd: the value is not valid "
                        "UTF-8"),
            std::string::npos)
      << o.text;
  EXPECT_FALSE(std::filesystem::exists(out));
  o = run("validate " + kDemo + " --set \"$(printf 'description=caf\\377')\"");
  EXPECT_EQ(o.code, 1) << o.text;
}

// Issue 13 row 15: a discrete policy on a continuous env passed validation and failed only when
// `train` opened it, after making the run directory. Validation now opens the pipeline (resources
// and graphs, nothing run), so `validate` refuses it at the resource, and `train` makes nothing.
TEST(Cli, ADiscretePolicyOnAContinuousEnvIsRefusedByValidationAtTheResource) {
  const std::string smoke = MF_SOURCE_DIR "/pipelines/mappo_smoke.json";
  const std::string set = " --set resources.env.params.continuous=true";
  Out o = run("validate " + smoke + set);
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_NE(o.text.find("mappo_smoke.json:/resources/actor: opening the pipeline failed: "
                        "resource 'actor' (mappo.actor): actor: parameter env names 'env', whose "
                        "action space is continuous; this resource needs discrete actions"),
            std::string::npos)
      << o.text;
  const std::string out = ::testing::TempDir() + "mf_cli_continuous_run";
  std::filesystem::remove_all(out);
  o = run("train " + smoke + set + " --quiet --out " + out);
  EXPECT_EQ(o.code, 1) << o.text;
  EXPECT_FALSE(std::filesystem::exists(out))
      << "train made a run directory for a pipeline that cannot open";
  EXPECT_EQ(run("validate " + smoke).code, 0);
}

}  // namespace
