// Helpers of the algorithm plugins' pipeline tests (tests/plugins/<algo>/): a training session of
// a shipped pipeline, resource states, their bitwise comparison and the episode log's rows.
#pragma once

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "graph/plugin_swap.h"
#include "tests/pipelines/pipeline_env.h"
#include "tools/train/train_session.h"

namespace mf::test {

// A TrainSession of pipelines/<file> with `sets` on `threads` threads (nullptr, with a gtest
// failure, when it does not load or open).
inline std::unique_ptr<train::TrainSession> shipped_session(const std::string& file, int threads,
                                                            const std::vector<std::string>& sets) {
  LoadResult r = load_shipped(file, sets);
  EXPECT_TRUE(r.ok()) << diagnostics_text(r);
  if (!r.ok()) return nullptr;
  train::SessionOptions o;
  o.threads = threads;
  auto s = train::TrainSession::create(r.pipeline, o);
  EXPECT_TRUE(s.ok()) << s.status().message();
  return s.ok() ? std::move(s.value()) : nullptr;
}

inline void run_to_end(train::TrainSession& s) {
  while (!s.done()) {
    Status st = s.run_episode();
    ASSERT_TRUE(st.ok()) << st.message();
  }
}

inline StateDict state_of(const Runtime& rt, const char* resource) {
  StateDict d;
  EXPECT_TRUE(rt.resource(resource)->save_state(d).ok());
  return d;
}

// Same tensors (bitwise), integers and scalars.
inline void expect_same(const StateDict& a, const StateDict& b, const std::string& what) {
  EXPECT_EQ(a.ints, b.ints) << what;
  EXPECT_EQ(a.scalars, b.scalars) << what;
  ASSERT_EQ(a.tensors.size(), b.tensors.size()) << what;
  for (const auto& [k, t] : a.tensors) {
    auto it = b.tensors.find(k);
    ASSERT_NE(it, b.tensors.end()) << what << ": " << k;
    EXPECT_TRUE(t.bitwise_equal(it->second)) << what << ": " << k;
  }
}

// Whether some tensor of `a` is missing from or differs in `b`.
inline bool tensors_differ(const StateDict& a, const StateDict& b) {
  for (const auto& [k, t] : a.tensors) {
    auto it = b.tensors.find(k);
    if (it == b.tensors.end() || !t.bitwise_equal(it->second)) return true;
  }
  return false;
}

// Every value of every row of the runtime's episode log, row after row.
inline std::vector<double> log_rows(const Runtime& rt) {
  const EpisodeReporter* log = reporter(rt);
  EXPECT_NE(log, nullptr);
  std::vector<double> rows;
  if (log == nullptr) return rows;
  for (int64_t i = 0; i < log->num_rows(); ++i)
    rows.insert(rows.end(), log->row(i), log->row(i) + log->columns().size());
  return rows;
}

inline void expect_same_bytes(const std::vector<double>& a, const std::vector<double>& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0);
}

// "Rebuilds" algorithm plugin `name`: a copy of the built library (MF_ALGO_PLUGIN_DIR) at a
// fresh path under `dir`, then hot-swaps it into `runtime` at the next tick boundary.
inline Result<SwapReport> swap_in_rebuilt(Runtime& runtime, const std::string& name,
                                          const std::filesystem::path& dir) {
  const std::filesystem::path rebuilt = dir / ("libmf_plugin_" + name + ".so");
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(std::string(MF_ALGO_PLUGIN_DIR) + "/libmf_plugin_" + name + ".so",
                             rebuilt, std::filesystem::copy_options::overwrite_existing);
  PluginLoader& loader = PipelineEnv::get().loader;
  return runtime.swap_with([&](SwapTarget& target, const TickInfo& tick) {
    return loader.hot_swap(name, rebuilt.string(), target, tick);
  });
}

}  // namespace mf::test
