#include "bench/executor_workload.h"

#include <string>

namespace mf::bench {

nlohmann::json executor_bench_pipeline(int threads) {
  using nlohmann::json;
  json nodes = json::array();
  nodes.push_back({{"id", "src"}, {"op", "core.constant"}, {"params", {{"value", 1.0}}}});
  for (int chain = 0; chain < 3; ++chain) {
    std::string prev = "src.out";
    for (int k = 0; k < 3; ++k) {
      std::string id = "s" + std::to_string(chain) + std::to_string(k);
      nodes.push_back(
          {{"id", id}, {"op", "core.scale"}, {"in", {{"x", prev}}}, {"params", {{"factor", 1.0}}}});
      prev = id + ".y";
    }
  }
  return json{{"pipeline", "bench-executor"},
              {"threads", threads},
              {"graphs", {{"bench", nodes}}},
              {"schedule", {{"episodes", 1}, {"episode", json::array({"bench"})}}}};
}

}  // namespace mf::bench
