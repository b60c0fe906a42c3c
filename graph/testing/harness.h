// Test harness: run one operator inside a real plan, load and edit pipelines, tap ports, run
// with 1 and 2 threads and compare outputs bit for bit.
#pragma once

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "graph/pipeline.h"
#include "graph/registry.h"
#include "graph/runtime.h"
#include "graph/value.h"

namespace mf::testing {

// A registry with core.* and testing.* registered (created once per process).
Registry& test_registry();

// Reads a JSON file (no validation); nullopt on a read or parse error.
std::optional<nlohmann::json> read_json_file(const std::string& path);

// Replaces node `id` of `graph` by operator `op` with `params`, keeping its inputs; the "uses"
// are dropped unless `keep_uses`. Returns false if the node does not exist.
bool replace_node(nlohmann::json& pipeline, const std::string& graph, const std::string& id,
                  const std::string& op, const nlohmann::json& params = nlohmann::json::object(),
                  bool keep_uses = false);

// Runs one operator with the given inputs inside a real pipeline: each input is a testing.feed
// node, resources are declared for the operator's slots, outputs are tapped.
class OperatorHarness {
 public:
  explicit OperatorHarness(std::string op, nlohmann::json params = nlohmann::json::object(),
                           Registry* registry = nullptr);
  OperatorHarness& input(const std::string& port, const Tensor& t);
  OperatorHarness& resource(const std::string& slot, const std::string& type,
                            nlohmann::json params = nlohmann::json::object());
  OperatorHarness& threads(int t);
  OperatorHarness& block_rows(int64_t rows);
  OperatorHarness& serial(bool s = true);
  OperatorHarness& seed(uint64_t s);

  // Validates and opens; diagnostics() tells why it failed.
  Status build();
  // Runs `ticks` ticks (episode 0, steps 0..ticks-1 after those already run).
  Status run(int64_t ticks = 1);
  // Replaces an input's value between ticks (same shape).
  void set_input(const std::string& port, const Tensor& t);

  const Value& output_value(const std::string& port) const;
  const Tensor& output(const std::string& port) const { return output_value(port).tensor; }
  const Diagnostics& diagnostics() const { return diagnostics_; }
  nlohmann::json pipeline_json() const;
  Runtime& runtime() { return *runtime_; }

 private:
  std::string feed_key(const std::string& port) const;
  std::string op_;
  nlohmann::json params_;
  Registry* registry_;
  std::vector<std::pair<std::string, Tensor>> inputs_;
  std::vector<std::tuple<std::string, std::string, nlohmann::json>> resources_;
  int threads_ = 1;
  int64_t block_rows_ = kDefaultBlockRows;
  bool serial_ = false;
  uint64_t seed_ = 0;
  std::string id_;
  Diagnostics diagnostics_;
  std::unique_ptr<Runtime> runtime_;
  int64_t step_ = 0;
};

// "graph/node.port" -> value, captured after every episode (keys get "@<episode>").
using Taps = std::map<std::string, Value>;

struct RunSpec {
  int threads = 2;
  ExecutorKind executor = ExecutorKind::kTbb;
  std::vector<std::string> taps;  // "graph/node.port"
  LoadOptions load;
  std::string dir = ".";  // for "extends" in in-memory JSON
};

// Validates `pipeline`, runs its whole schedule and returns the tapped values.
Result<Taps> run_and_tap(const nlohmann::json& pipeline, const RunSpec& spec,
                         Registry* registry = nullptr);

// "" when both tap sets hold the same keys with bitwise-equal values, else the first difference.
std::string compare_taps(const Taps& a, const Taps& b);

}  // namespace mf::testing
