// Parameters and optimiser moments in the one mf::StateDict: the saved layout (keys, f32
// [rows, cols] tensors, step counters), an exact resume, and load errors that name the entry.
// The checkpoint file format itself is tested with tools/train (train_session_test).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "base/state_dict.h"
#include "operators/nn/modules.h"
#include "operators/nn/optim.h"

namespace mf::nn {
namespace {

// A network + optimiser trained a few steps on a fixed problem.
struct Learner {
  ParamStore<float> store;
  Mlp<float> actor;
  Adam<float> adam;
  Tape<float> tape;
  explicit Learner(uint64_t seed)
      : actor(store, "actor", MlpConfig{6, {8}, 3, Act::kTanh},
              rng::StreamKey::make(seed, 1, 0, 0)),
        adam(store, AdamConfig{}) {}
  void train(int steps) {
    Mat<float> x(16, 6);
    for (int i = 0; i < 16; ++i)
      for (int j = 0; j < 6; ++j) x(i, j) = std::sin(float(i * 7 + j));
    std::vector<int32_t> y(16);
    for (int i = 0; i < 16; ++i) y[i] = i % 3;
    for (int s = 0; s < steps; ++s) {
      tape.reset();
      tape.backward(tape.cross_entropy(actor.forward(tape, tape.input(x)), y));
      adam.step();
    }
  }
  StateDict state() const {
    StateDict d;
    store.save(d, "actor/");
    adam.save(d, "actor_opt/");
    return d;
  }
  Status restore(const StateDict& d) {
    MF_RETURN_IF_ERROR(store.load(d, "actor/"));
    return adam.load(d, "actor_opt/");
  }
};

bool same_values(const Learner& a, const Learner& b) {
  return std::memcmp(a.store.values(), b.store.values(), a.store.size() * sizeof(float)) == 0;
}

// The layout checkpoints written before nn used mf::StateDict directly hold: one f32 tensor
// [rows, cols] per parameter and per optimiser moment, the step count as an integer.
TEST(NnState, SavesEveryParameterAndMomentAsAnF32RowsByColsTensor) {
  Learner a(1);
  a.train(3);
  const StateDict d = a.state();
  std::vector<std::string> expected;
  for (const auto& e : a.store.entries())
    for (const char* p : {"actor/", "actor_opt/m/", "actor_opt/v/"}) expected.push_back(p + e.name);
  std::sort(expected.begin(), expected.end());
  std::vector<std::string> keys;
  for (const auto& [k, t] : d.tensors) keys.push_back(k);
  EXPECT_EQ(keys, expected);
  for (const auto& e : a.store.entries()) {
    const Tensor& t = d.tensors.at("actor/" + e.name);
    EXPECT_EQ(t.dtype(), DType::kF32);
    EXPECT_EQ(t.shape(), (Shape{e.rows, e.cols})) << e.name;
    EXPECT_EQ(std::memcmp(t.f32(), a.store.values() + e.offset, t.bytes()), 0) << e.name;
  }
  EXPECT_EQ(d.ints.size(), 1u);
  EXPECT_EQ(d.ints.at("actor_opt/step"), 3);
  EXPECT_TRUE(d.scalars.empty());
  EXPECT_TRUE(d.strings.empty());
}

TEST(NnState, RestoredLearnerContinuesBitForBit) {
  Learner a(1);
  a.train(5);
  // Through the JSON form as well, so that nothing is lost on the way to a file.
  auto d = StateDict::from_json(a.state().to_json());
  ASSERT_TRUE(d.ok()) << d.status().message();
  Learner b(2);  // different init
  ASSERT_FALSE(same_values(a, b));
  Status s = b.restore(d.value());
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_TRUE(same_values(a, b));
  EXPECT_EQ(b.adam.steps(), 5);
  a.train(7);
  b.train(7);
  EXPECT_TRUE(same_values(a, b));
  EXPECT_EQ(b.adam.steps(), 12);
}

TEST(NnState, WrongShapeDtypeMissingAndExtraTensorsAreRefusedByName) {
  Learner a(1);
  a.train(2);
  auto refused = [&](const StateDict& d, const std::string& why) {
    Learner b(3);
    Status s = b.restore(d);
    ASSERT_FALSE(s.ok()) << why;
    EXPECT_NE(s.message().find(why), std::string::npos) << s.message();
  };
  StateDict d = a.state();
  d.tensors["actor/actor.l1.b"] = Tensor(DType::kF32, Shape{3, 1});
  refused(d, "tensor 'actor/actor.l1.b' has shape [3, 1], expected [1, 3]");

  d = a.state();
  d.tensors["actor/actor.l1.b"] = Tensor(DType::kI32, Shape{1, 3});
  refused(d, "tensor 'actor/actor.l1.b' is i32, expected f32");

  d = a.state();
  d.tensors.erase("actor_opt/v/actor.l0.w");
  refused(d, "missing tensor 'actor_opt/v/actor.l0.w'");

  d = a.state();
  d.tensors["actor/stray"] = Tensor(DType::kF32, Shape{1, 1});
  refused(d, "unexpected extra tensor 'actor/stray'");

  d = a.state();
  d.ints.erase("actor_opt/step");
  refused(d, "missing integer 'actor_opt/step'");

  // Entries outside the learner's prefixes belong to someone else and are left alone.
  d = a.state();
  d.tensors["critic/w"] = Tensor(DType::kF32, Shape{1, 1});
  d.ints["train/episode"] = 4;
  Learner b(3);
  EXPECT_TRUE(b.restore(d).ok());
}

}  // namespace
}  // namespace mf::nn
