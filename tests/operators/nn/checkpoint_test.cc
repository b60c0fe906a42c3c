#include "operators/nn/checkpoint.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "operators/nn/modules.h"
#include "operators/nn/optim.h"

namespace mf::nn {
namespace {

namespace fs = std::filesystem;

std::string temp_path(const std::string& name) {
  fs::path dir = fs::temp_directory_path() / ("mf_nn_ckpt_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

void spit(const std::string& p, const std::string& s) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f << s;
}

// A network + optimiser + counters, trained a few steps on a fixed problem.
struct Learner {
  ParamStore<float> store;
  Mlp<float> actor;
  Adam<float> adam;
  Tape<float> tape;
  int64_t episode = 0;
  double lr_scale = 1.0;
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
      ++episode;
    }
  }
  StateDict state() const {
    StateDict d;
    store.save(d, "actor/");
    adam.save(d, "actor_opt/");
    d.integers["train/episode"] = episode;
    d.scalars["train/lr_scale"] = lr_scale;
    return d;
  }
  Status restore(const StateDict& d) {
    Status s = store.load(d, "actor/");
    if (s.ok()) s = adam.load(d, "actor_opt/");
    if (s.ok()) s = d.get_integer("train/episode", episode);
    if (s.ok()) s = d.get_scalar("train/lr_scale", lr_scale);
    if (s.ok()) s = d.check_no_extra({"actor/", "actor_opt/", "train/"});
    return s;
  }
};

TEST(Checkpoint, RoundTripsBitForBitAndResumesExactly) {
  Learner a(1);
  a.train(5);
  a.lr_scale = 0.1 + 0.2;  // not exactly representable in decimal
  const std::string path = temp_path("rt.mfckpt");
  ASSERT_TRUE(write_checkpoint(path, a.state()).ok());
  StateDict d;
  Status s = read_checkpoint(path, d);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(d.source, path);
  Learner b(2);  // different init
  s = b.restore(d);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ(b.lr_scale, a.lr_scale);
  EXPECT_EQ(b.episode, 5);
  EXPECT_EQ(std::memcmp(a.store.values(), b.store.values(), a.store.size() * sizeof(float)), 0);
  a.train(7);
  b.train(7);
  EXPECT_EQ(std::memcmp(a.store.values(), b.store.values(), a.store.size() * sizeof(float)), 0);
  EXPECT_EQ(b.adam.steps(), 12);
  // Writing again gives the identical file.
  const std::string p2 = temp_path("rt2.mfckpt"), p3 = temp_path("rt3.mfckpt");
  ASSERT_TRUE(write_checkpoint(p2, a.state()).ok());
  ASSERT_TRUE(write_checkpoint(p3, b.state()).ok());
  EXPECT_EQ(slurp(p2), slurp(p3));
  EXPECT_FALSE(fs::exists(p2 + ".tmp." + std::to_string(::getpid())));
}

class CorruptCheckpoint : public ::testing::Test {
 protected:
  void SetUp() override {
    learner.train(2);
    path = temp_path("c.mfckpt");
    ASSERT_TRUE(write_checkpoint(path, learner.state()).ok());
    bytes = slurp(path);
  }
  Status load(const std::string& contents) {
    const std::string p = temp_path("bad.mfckpt");
    spit(p, contents);
    StateDict d;
    Status s = read_checkpoint(p, d);
    if (!s.ok()) return s;
    Learner other(3);
    return other.restore(d);
  }
  Learner learner{1};
  std::string path, bytes;
};

TEST_F(CorruptCheckpoint, FlippedPayloadByteIsAChecksumErrorNamingTheTensor) {
  std::string b = bytes;
  b[b.size() - 3] ^= 0x10;  // inside the last tensor
  Status s = load(b);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("checksum mismatch in tensor '"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("bad.mfckpt"), std::string::npos);
}

TEST_F(CorruptCheckpoint, FlippedHeaderByteIsDetected) {
  std::string b = bytes;
  size_t pos = b.find("actor/actor.l0.w");
  ASSERT_NE(pos, std::string::npos);
  b[pos + 2] ^= 0x01;
  Status s = load(b);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("header checksum mismatch"), std::string::npos) << s.message();
}

TEST_F(CorruptCheckpoint, TruncatedFileIsReported) {
  for (size_t keep : {bytes.size() - 1, bytes.size() / 2, size_t(20)}) {
    Status s = load(bytes.substr(0, keep));
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.message().find("truncated"), std::string::npos) << s.message();
  }
  EXPECT_FALSE(load("").ok());
}

TEST_F(CorruptCheckpoint, WrongVersionIsRefusedWithBothVersions) {
  std::string b = bytes;
  ASSERT_EQ(b.compare(0, 9, "MFCKPT 1 "), 0);
  b[7] = '7';
  Status s = load(b);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("version 7"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("version 1"), std::string::npos) << s.message();
}

TEST_F(CorruptCheckpoint, WrongShapeMissingAndExtraNamesAreReportedByName) {
  StateDict d = learner.state();
  d.tensors["actor/actor.l1.b"].shape = {3, 1};
  std::string p = temp_path("shape.mfckpt");
  ASSERT_TRUE(write_checkpoint(p, d).ok());
  Status s = load(slurp(p));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("'actor/actor.l1.b' has shape [3, 1], expected [1, 3]"),
            std::string::npos)
      << s.message();

  d = learner.state();
  d.tensors.erase("actor_opt/v/actor.l0.w");
  ASSERT_TRUE(write_checkpoint(p, d).ok());
  s = load(slurp(p));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("missing tensor 'actor_opt/v/actor.l0.w'"), std::string::npos)
      << s.message();

  d = learner.state();
  d.tensors["actor/stray"] = Tensor{{1, 1}, {1.0f}};
  ASSERT_TRUE(write_checkpoint(p, d).ok());
  s = load(slurp(p));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("extra tensor 'actor/stray'"), std::string::npos) << s.message();

  d = learner.state();
  d.integers["other/thing"] = 1;
  ASSERT_TRUE(write_checkpoint(p, d).ok());
  s = load(slurp(p));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("extra integer 'other/thing'"), std::string::npos) << s.message();
}

TEST_F(CorruptCheckpoint, NotACheckpointAndMissingFile) {
  Status s = load("hello world\n");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("not a marlflow checkpoint"), std::string::npos);
  StateDict d;
  s = read_checkpoint(temp_path("does_not_exist"), d);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("does_not_exist"), std::string::npos);
}

}  // namespace
}  // namespace mf::nn
