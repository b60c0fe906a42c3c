// libFuzzer target: the replay state of a checkpoint (operators/rl/replay_buffer.h,
// ReplayBuffer::load) after the checkpoint reader, then sampling from what was loaded, as a
// resumed QMIX run does.
//
// The first input byte picks raw or checksum-repaired reading, as in checkpoint_fuzz.cc. The
// buffer's shape comes from the checkpoint itself (capacity from <prefix>.capacity, T from the
// terminated tensor [S, T], N and obs_dim from obs [S, (T+1) N, obs_dim]), the way a pipeline
// whose parameters match the checkpoint would build it; shapes over a bound are skipped, since a
// real buffer's size is limited by validation before it exists. Every input must load or give an
// error naming the entry; a buffer that loaded must sample within its storage.
#include <cstddef>
#include <cstdint>
#include <string>

#include "operators/rl/replay_buffer.h"
#include "tests/fuzz/checksum_repair.h"
#include "tools/train/checkpoint.h"

namespace {

// The prefix of the first replay state in `d` ("" when there is none): the name before
// ".capacity" of an int entry that has a ".size" sibling.
std::string replay_prefix(const mf::StateDict& d) {
  const std::string cap = ".capacity";
  for (const auto& [name, v] : d.ints) {
    if (name.size() <= cap.size() || name.compare(name.size() - cap.size(), cap.size(), cap) != 0)
      continue;
    const std::string p = name.substr(0, name.size() - cap.size());
    if (d.ints.count(p + ".size")) return p;
  }
  return "";
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if ((data[0] & 1) == 0) bytes = mf::fuzz::repair_checksums(bytes);
  auto read = mf::train::parse_checkpoint(bytes, "<fuzz>");
  if (!read.ok()) return 0;
  const mf::StateDict& d = read.value();
  const std::string p = replay_prefix(d);
  if (p.empty()) return 0;

  mf::rl::ReplayConfig c;
  c.capacity = static_cast<int>(std::min<int64_t>(d.ints.at(p + ".capacity"), 1 << 20));
  c.episode_length = 1;
  c.agents = 1;
  c.obs_dim = 1;
  const auto term = d.tensors.find(p + ".terminated");
  const auto obs = d.tensors.find(p + ".obs");
  if (term != d.tensors.end() && obs != d.tensors.end() && term->second.shape().rank() == 2 &&
      obs->second.shape().rank() == 3) {
    const int64_t T = term->second.shape()[1];
    if (T < 1 || obs->second.shape()[1] % (T + 1) != 0) return 0;
    const int64_t N = obs->second.shape()[1] / (T + 1), dim = obs->second.shape()[2];
    if (N < 1 || dim < 1 || T > 4096 || N > 256 || dim > 4096) return 0;
    c.episode_length = static_cast<int>(T);
    c.agents = static_cast<int>(N);
    c.obs_dim = static_cast<int>(dim);
  }
  if (!c.check().empty()) return 0;
  if (static_cast<int64_t>(c.capacity) * c.floats_per_slot() > (int64_t{1} << 24)) return 0;

  mf::rl::ReplayBuffer buffer(c);
  if (!buffer.load(d, p).ok()) return 0;
  mf::rl::TransitionBatch transitions(c, 8);
  buffer.sample_transitions(mf::rng::StreamKey{}, 8, transitions);
  mf::rl::EpisodeBatch episodes(c, 2);
  buffer.sample_episodes(mf::rng::StreamKey{}, 2, episodes);
  // What the learner does with a sampled batch: read every field.
  double sum = 0;
  for (int32_t a : transitions.actions) sum += a;
  sum += transitions.rewards.sum() + transitions.obs.sum() + transitions.next_obs.sum() +
         episodes.obs.sum() + episodes.rewards.sum();
  (void)sum;
  return 0;
}
