// Writes the generated part of the fuzzers' seed corpora (tools/fuzz.sh adds the shipped
// pipelines, the golden cases and checkpoints of real training runs):
//   OUT/checkpoint/*         small checkpoints of every entry kind, by the real writer
//   OUT/replay_checkpoint/*  replay states (empty, part-filled, wrapped) saved by ReplayBuffer
// Each file starts with the mode byte of checkpoint_fuzz.cc (0: checksums repaired, 1: raw), and
// each state is written in both modes.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "operators/rl/replay_buffer.h"
#include "tools/train/checkpoint.h"

namespace fs = std::filesystem;

namespace {

bool write_seed(const fs::path& dir, const std::string& name, const mf::StateDict& d) {
  fs::create_directories(dir);
  const fs::path tmp = dir / (name + ".ckpt");
  if (mf::Status s = mf::train::write_checkpoint(tmp.string(), d); !s.ok()) {
    std::cerr << "fuzz_seeds: " << s.message() << "\n";
    return false;
  }
  std::ifstream f(tmp, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  fs::remove(tmp);
  for (char mode : {'\0', '\1'}) {
    std::ofstream out(dir / (name + (mode ? ".raw" : ".repaired")), std::ios::binary);
    out << mode << ss.str();
  }
  return true;
}

mf::StateDict replay_state(int committed_batches) {
  mf::rl::ReplayConfig c;
  c.capacity = 4;
  c.episode_length = 3;
  c.envs = 2;
  c.agents = 2;
  c.obs_dim = 3;
  mf::rl::ReplayBuffer b(c);
  std::vector<float> obs(static_cast<size_t>(c.envs * c.agents * c.obs_dim));
  std::vector<int32_t> actions(static_cast<size_t>(c.envs * c.agents));
  std::vector<float> rewards(actions.size());
  std::vector<int32_t> terminated(static_cast<size_t>(c.envs));
  for (int e = 0; e < committed_batches; ++e) {
    if (!b.begin_episodes().ok()) std::abort();
    for (int t = 0; t < c.episode_length; ++t) {
      for (size_t i = 0; i < obs.size(); ++i) obs[i] = 0.25f * static_cast<float>(e + t + i);
      for (size_t i = 0; i < actions.size(); ++i)
        actions[i] = static_cast<int32_t>((e + t + i) % 5);
      for (size_t i = 0; i < rewards.size(); ++i) rewards[i] = -0.5f * static_cast<float>(t + i);
      terminated[0] = t == c.episode_length - 1;
      if (!b.write_step(t, obs.data(), actions.data(), rewards.data(), terminated.data()).ok())
        std::abort();
    }
    if (!b.write_final(obs.data()).ok() || !b.commit().ok()) std::abort();
  }
  mf::StateDict d;
  b.save(d, "resources.replay.replay");
  return d;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz_seeds OUT_DIR\n";
    return 1;
  }
  const fs::path out = argv[1];
  bool ok = true;

  mf::StateDict small;
  mf::Tensor w(mf::DType::kF32, mf::Shape({2, 3}));
  for (int i = 0; i < 6; ++i) w.data<float>()[i] = 0.5f * static_cast<float>(i) - 1.0f;
  small.tensors["actor.w"] = w;
  mf::Tensor idx(mf::DType::kI32, mf::Shape({4}));
  for (int i = 0; i < 4; ++i) idx.data<int32_t>()[i] = i - 1;
  small.tensors["ids"] = idx;
  small.tensors["empty"] = mf::Tensor(mf::DType::kF32, mf::Shape({0, 5}));
  small.scalars["run.lr"] = 3e-4;
  small.ints["session.next_episode"] = 7;
  small.strings["plugin"] = "mappo";
  ok &= write_seed(out / "checkpoint", "small", small);
  ok &= write_seed(out / "checkpoint", "nothing", mf::StateDict{});

  for (int batches : {0, 1, 3})
    ok &= write_seed(out / "replay_checkpoint", "replay_" + std::to_string(batches),
                     replay_state(batches));
  return ok ? 0 : 1;
}
