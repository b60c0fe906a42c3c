// Trains a shipped pipeline to the end of its schedule in process (train::TrainSession, the loop
// `marlflow train` runs) and evaluates the trained weights greedily by its evaluation section
// (train::Evaluator), for the seeded learning tests of every algorithm.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mf::test {

struct Learned {
  bool ok = false;
  int64_t env_steps = 0;
  int64_t episodes = 0;     // evaluation episodes
  double mean = 0, se = 0;  // greedy raw_return and its standard error
};

// Failures are reported through gtest (ok stays false); prints one line with the result, the
// bar and the margin.
Learned learn_and_evaluate(const std::string& file, const std::vector<std::string>& sets,
                           const char* label, double bar, double random_return);

std::vector<std::string> operator+(std::vector<std::string> a, const std::vector<std::string>& b);

}  // namespace mf::test
