// TrainSession on the smoke pipelines: counters, checkpoint round trip (a restored session ends
// bitwise where an uninterrupted one does), the checkpoint format's refusals, and an IPPO -> MAPPO
// swap that keeps the actor's weights bit for bit and rebuilds the critic.
#include "tools/train/train_session.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "tests/pipelines/pipeline_env.h"
#include "tools/train/checkpoint.h"

namespace mf::test {
namespace {

namespace fs = std::filesystem;
using train::TrainSession;

std::unique_ptr<TrainSession> session_of(const std::string& file, int threads = 1,
                                         const std::vector<std::string>& sets = {}) {
  LoadResult r = load_shipped(file, sets);
  EXPECT_TRUE(r.ok()) << diagnostics_text(r);
  if (!r.ok()) return nullptr;
  train::SessionOptions o;
  o.threads = threads;
  auto s = TrainSession::create(r.pipeline, o);
  EXPECT_TRUE(s.ok()) << s.status().message();
  return s.ok() ? std::move(s.value()) : nullptr;
}

int64_t param(const Pipeline& p, const std::string& res, const std::string& name) {
  return p.canonical.at("resources").at(res).at("params").at(name).get<int64_t>();
}

bool same_tensors(const StateDict& a, const StateDict& b) {
  if (a.tensors.size() != b.tensors.size()) return false;
  for (const auto& [k, t] : a.tensors) {
    auto it = b.tensors.find(k);
    if (it == b.tensors.end() || !t.bitwise_equal(it->second)) return false;
  }
  return true;
}

bool same_state(const StateDict& a, const StateDict& b) {
  return same_tensors(a, b) && a.ints == b.ints && a.strings == b.strings &&
         a.scalars.size() == b.scalars.size();
}

StateDict runtime_state(const TrainSession& s) {
  StateDict d;
  EXPECT_TRUE(s.runtime().save_state(d).ok());
  return d;
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("mf_train_session_" + std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

std::string read_all(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

uint64_t get_u64(const char* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i)
    v |= static_cast<uint64_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}

void write_all(const fs::path& p, const std::string& s) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f << s;
}

TEST(TrainSession, CountersFollowThePipeline) {
  auto s = session_of("mappo_smoke.json");
  ASSERT_NE(s, nullptr);
  const Pipeline& p = s->pipeline();
  EXPECT_EQ(s->total_episodes(), p.schedule.episodes);
  ASSERT_TRUE(s->run_episode().ok());
  ASSERT_TRUE(s->run_episode().ok());
  const int64_t envs = param(p, "env", "envs"), steps = param(p, "env", "max_cycles");
  const int64_t agents = param(p, "env", "agents");
  const int64_t per_update = param(p, "actor", "epochs") * param(p, "actor", "minibatches") +
                             param(p, "critic", "epochs") * param(p, "critic", "minibatches");
  const train::Counters c = s->counters();
  EXPECT_EQ(s->next_episode(), 2);
  EXPECT_EQ(c.env_steps, 2 * envs * steps);
  EXPECT_EQ(c.agent_steps, agents * c.env_steps);
  EXPECT_EQ(c.episodes, 2 * envs);
  EXPECT_EQ(c.gradient_steps, 2 * per_update);
}

TEST(TrainSession, RestoredCheckpointEndsBitwiseWhereAnUninterruptedRunDoes) {
  TempDir tmp;
  auto a = session_of("mappo_smoke.json", 1);
  ASSERT_NE(a, nullptr);
  ASSERT_TRUE(a->run_episode().ok());
  ASSERT_TRUE(a->run_episode().ok());
  const std::string ckpt = (tmp.path / "two.ckpt").string();
  StateDict extra;
  extra.ints["metrics_csv_bytes"] = 1234;
  ASSERT_TRUE(a->save_checkpoint(ckpt, &extra).ok());
  while (!a->done()) ASSERT_TRUE(a->run_episode().ok());

  auto b = session_of("mappo_smoke.json", 2);  // another thread count: same numbers
  ASSERT_NE(b, nullptr);
  StateDict back;
  Status st = b->load_checkpoint(ckpt, &back);
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(back.ints.at("metrics_csv_bytes"), 1234);
  EXPECT_EQ(b->next_episode(), 2);
  EXPECT_EQ(b->counters().env_steps, a->counters().env_steps / 2);
  while (!b->done()) ASSERT_TRUE(b->run_episode().ok());
  EXPECT_TRUE(same_state(runtime_state(*a), runtime_state(*b)));
  EXPECT_EQ(a->counters().gradient_steps, b->counters().gradient_steps);
  EXPECT_EQ(a->runtime().ticks(), b->runtime().ticks());
}

// Validation's memory estimate counts the state a checkpoint copies out of the resources
// (MemoryPart::saved, held while one is written or read): it is
// exactly the tensor bytes of an opened runtime's state for every smoke pipeline. QMIX's replay
// counts as full, which it is after two schedule episodes of 8 envs with room for 16 episodes.
TEST(TrainSession, TheMemoryEstimateCountsExactlyTheStateACheckpointCopies) {
  struct Case {
    std::string file;
    std::vector<std::string> sets;
    int episodes;
  };
  for (const Case& c : {Case{"mappo_smoke.json", {}, 1}, Case{"ippo_smoke.json", {}, 1},
                        Case{"gacrl_smoke.json", {}, 1},
                        Case{"qmix_smoke.json", {"resources.replay.params.capacity=16"}, 2}}) {
    LoadResult r = load_shipped(c.file, c.sets);
    ASSERT_TRUE(r.ok()) << diagnostics_text(r);
    const MemoryEstimate est = estimate_memory(*r.pipeline);
    auto s = session_of(c.file, 1, c.sets);
    ASSERT_NE(s, nullptr);
    for (int e = 0; e < c.episodes; ++e) ASSERT_TRUE(s->run_episode().ok());
    EXPECT_GT(est.saved, 0) << c.file;
    // Not counted: the episode log's rows of the episode just run (E rows of a few metrics),
    // which the driver moves to metrics.csv after each episode.
    StateDict state = runtime_state(*s);
    std::erase_if(state.tensors,
                  [](const auto& t) { return t.first.rfind("resources.log.", 0) == 0; });
    EXPECT_EQ(est.saved, state.tensor_bytes()) << c.file;
    // Counted once among the items: a write streams the file from the state, a read parses the
    // file into it.
    bool listed = false;
    for (const MemoryItem& item : est.items)
      listed |= item.what.rfind("checkpoint state", 0) == 0 && item.bytes == est.saved;
    EXPECT_TRUE(listed) << c.file;
    // An evaluation never checkpoints.
    for (const MemoryItem& item : estimate_memory(*r.pipeline, MemoryUse::kEvaluate).items)
      EXPECT_NE(item.what.rfind("checkpoint state", 0), 0u) << c.file;
  }
}

// Two sessions of the same pipeline in one process, with unrelated allocations in between,
// end bitwise equal: nothing in the graph path (plugins, operators, executor) keeps state across
// runtimes or depends on where the heap puts its buffers.
TEST(TrainSession, ASecondSessionInTheSameProcessRepeatsTheFirstBitwise) {
  auto run = [](size_t junk_bytes) {
    std::vector<std::unique_ptr<char[]>> junk;
    for (size_t n = 8; n <= junk_bytes; n *= 3) junk.push_back(std::make_unique<char[]>(n + 7));
    auto s = session_of("mappo_learn.json", 2);
    EXPECT_NE(s, nullptr);
    if (s == nullptr) return StateDict{};
    for (int e = 0; e < 12; ++e) EXPECT_TRUE(s->run_episode().ok());
    return runtime_state(*s);
  };
  const StateDict first = run(0);
  const StateDict second = run(1 << 20);
  ASSERT_FALSE(first.tensors.empty());
  EXPECT_TRUE(same_state(first, second));
}

// The PPO plugin's linear learning-rate decay is a function of the schedule episode: decayed to
// 0 over one episode, the first update moves the actor and critic and every later one leaves
// them bitwise unchanged (Adam with lr 0), while the constant-lr run keeps moving.
TEST(TrainSession, LearningRateDecayToZeroFreezesTheNetworksAfterItsEpisodes) {
  const std::vector<std::string> decay = {"resources.actor.params.lr_decay_episodes=1",
                                          "resources.critic.params.lr_decay_episodes=1"};
  auto decayed = session_of("mappo_smoke.json", 1, decay);
  auto constant = session_of("mappo_smoke.json", 1);
  ASSERT_NE(decayed, nullptr);
  ASSERT_NE(constant, nullptr);
  auto nets = [](const TrainSession& s) {  // the weights, without the optimiser's moments
    StateDict d = runtime_state(s), out;
    for (const char* r : {"actor", "critic"})
      for (const auto& [k, t] : d.sub(std::string("resources.") + r).tensors)
        if (k.find("opt/") == std::string::npos) out.tensors.emplace(std::string(r) + "." + k, t);
    return out;
  };
  const StateDict initial = nets(*decayed);
  ASSERT_TRUE(decayed->run_episode().ok());
  ASSERT_TRUE(constant->run_episode().ok());
  const StateDict after_first = nets(*decayed);
  EXPECT_FALSE(same_tensors(initial, after_first));         // episode 0 trains at the full lr
  EXPECT_TRUE(same_tensors(after_first, nets(*constant)));  // ... the same lr as constant
  ASSERT_TRUE(decayed->run_episode().ok());
  ASSERT_TRUE(constant->run_episode().ok());
  EXPECT_TRUE(same_tensors(after_first, nets(*decayed)));    // lr 0 from episode 1 on
  EXPECT_FALSE(same_tensors(after_first, nets(*constant)));  // constant lr keeps training
}

TEST(Checkpoint, RoundTripsEveryKindOfEntryExactly) {
  TempDir tmp;
  StateDict d;
  Tensor f(DType::kF32, Shape{2, 3});
  for (int i = 0; i < 6; ++i) f.f32()[i] = 0.1f * static_cast<float>(i) - 0.25f;
  Tensor i32(DType::kI32, Shape{5});
  for (int i = 0; i < 5; ++i) i32.i32()[i] = -7 * i;
  d.tensors["a.f"] = f;
  d.tensors["b.i"] = i32;
  d.tensors["c.empty"] = Tensor(DType::kF32, Shape{0});
  d.scalars["pi"] = 3.141592653589793;
  d.scalars["nan"] = std::numeric_limits<double>::quiet_NaN();
  d.ints["big"] = (int64_t{1} << 62) + 5;
  d.strings["s"] = "hello, \"world\"";
  const std::string path = (tmp.path / "x.ckpt").string();
  ASSERT_TRUE(train::write_checkpoint(path, d).ok());
  auto r = train::read_checkpoint(path);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(same_tensors(d, r.value()));
  EXPECT_EQ(r.value().scalars.at("pi"), 3.141592653589793);
  EXPECT_TRUE(std::isnan(r.value().scalars.at("nan")));
  EXPECT_EQ(r.value().ints, d.ints);
  EXPECT_EQ(r.value().strings, d.strings);
  // No temp file is left beside it.
  int files = 0;
  for (const auto& e : fs::directory_iterator(tmp.path)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

// The reader reads a file in place (each tensor straight into the state, no whole-file buffer):
// a FIFO or a directory named as a checkpoint is refused by name instead of being waited on or
// read; the same bytes parse identically from a file and from memory.
TEST(Checkpoint, ReadsOnlyRegularFilesAndTheSameFromAFileAndFromMemory) {
  TempDir tmp;
  const fs::path fifo = tmp.path / "fifo.ckpt";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const fs::path& p : {fifo, tmp.path}) {
    auto r = train::read_checkpoint(p.string());
    ASSERT_FALSE(r.ok()) << p;
    EXPECT_NE(r.status().message().find("checkpoint '" + p.string() + "': not a regular file"),
              std::string::npos)
        << r.status().message();
  }
  auto s = session_of("qmix_smoke.json");
  ASSERT_NE(s, nullptr);
  ASSERT_TRUE(s->run_episode().ok());
  const fs::path good = tmp.path / "good.ckpt";
  ASSERT_TRUE(s->save_checkpoint(good.string()).ok());
  auto from_file = train::read_checkpoint(good.string());
  auto from_memory = train::parse_checkpoint(read_all(good), good.string());
  ASSERT_TRUE(from_file.ok()) << from_file.status().message();
  ASSERT_TRUE(from_memory.ok()) << from_memory.status().message();
  EXPECT_GT(from_file.value().tensor_bytes(), 100000);  // the replay's episodes are in it
  EXPECT_TRUE(same_state(from_file.value(), from_memory.value()));
}

TEST(Checkpoint, RefusesTruncationCorruptionAndAnotherVersionNamingTheFile) {
  TempDir tmp;
  auto s = session_of("mappo_smoke.json");
  ASSERT_NE(s, nullptr);
  ASSERT_TRUE(s->run_episode().ok());
  const fs::path good = tmp.path / "good.ckpt";
  ASSERT_TRUE(s->save_checkpoint(good.string()).ok());
  const std::string bytes = read_all(good);
  ASSERT_GT(bytes.size(), 1000u);

  auto expect_refused = [&](const std::string& name, const std::string& content,
                            const std::string& why) {
    const fs::path p = tmp.path / name;
    write_all(p, content);
    auto r = train::read_checkpoint(p.string());
    ASSERT_FALSE(r.ok()) << name;
    EXPECT_NE(r.status().message().find(p.string()), std::string::npos) << r.status().message();
    EXPECT_NE(r.status().message().find(why), std::string::npos) << r.status().message();
  };
  expect_refused("truncated.ckpt", bytes.substr(0, bytes.size() - 100), "truncated");
  std::string flipped = bytes;
  flipped[flipped.size() - 50] = static_cast<char>(flipped[flipped.size() - 50] ^ 0x01);
  expect_refused("flipped.ckpt", flipped, "checksum mismatch");
  std::string header_flip = bytes;
  header_flip[20] = static_cast<char>(header_flip[20] ^ 0x20);
  expect_refused("header.ckpt", header_flip, "header checksum");
  // Another version, in the magic or in the header: refused naming the file and both versions.
  std::string version = bytes;
  version[7] = '2';  // "MFCKPT02"
  expect_refused("version.ckpt", version, "format version '02', this build reads version 1");
  std::string header_version = bytes;
  const uint64_t hlen = get_u64(bytes.data() + 8);
  const size_t at = header_version.find("\"version\":1,");
  ASSERT_LT(at + 10, 16 + hlen);
  header_version[at + 10] = '7';
  const uint64_t sum = XXH64(header_version.data() + 16, hlen, 0);
  for (int i = 0; i < 8; ++i)
    header_version[16 + hlen + i] = static_cast<char>((sum >> (8 * i)) & 0xff);
  expect_refused("header_version.ckpt", header_version,
                 "format version 7, this build reads version 1");
  expect_refused("other.ckpt", "not a checkpoint at all, just text", "bad magic");
  auto missing = train::read_checkpoint((tmp.path / "does_not_exist.ckpt").string());
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("does_not_exist.ckpt': cannot open"), std::string::npos)
      << missing.status().message();
  // And the session refuses to load it.
  auto s2 = session_of("mappo_smoke.json");
  ASSERT_NE(s2, nullptr);
  EXPECT_FALSE(s2->load_checkpoint((tmp.path / "flipped.ckpt").string()).ok());
}

// Row 10 of issue 13: a checkpoint whose checksums are valid but whose weights hold a NaN or an
// infinity is refused, naming the file and the tensor; a NaN scalar (a bit pattern) still loads.
TEST(Checkpoint, RefusesNonFiniteTensorsNamingTheFileAndTheTensor) {
  TempDir tmp;
  for (const float bad :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
        -std::numeric_limits<float>::infinity()}) {
    StateDict d;
    Tensor w(DType::kF32, Shape{2, 3});
    for (int i = 0; i < 6; ++i) w.f32()[i] = 0.5f;
    w.f32()[4] = bad;
    d.tensors["resources.actor.w0"] = w;
    d.tensors["resources.actor.b0"] = Tensor(DType::kF32, Shape{3});
    const std::string path = (tmp.path / "nan.ckpt").string();
    ASSERT_TRUE(train::write_checkpoint(path, d).ok());
    auto r = train::read_checkpoint(path);
    ASSERT_FALSE(r.ok());
    const std::string m = r.status().message();
    EXPECT_NE(m.find(path), std::string::npos) << m;
    EXPECT_NE(m.find("tensor 'resources.actor.w0' holds a non-finite value"), std::string::npos)
        << m;
    EXPECT_NE(m.find(" at element 4"), std::string::npos) << m;
    // The session refuses it too.
    auto s = session_of("mappo_smoke.json");
    ASSERT_NE(s, nullptr);
    EXPECT_FALSE(s->load_checkpoint(path).ok());
  }
  Tensor t(DType::kF32, Shape{3});
  t.f32()[0] = 1.0f;
  t.f32()[1] = std::numeric_limits<float>::quiet_NaN();
  t.f32()[2] = -2.0f;
  EXPECT_EQ(train::describe_non_finite(t), "nan at element 1");
  EXPECT_EQ(train::describe_non_finite(Tensor(DType::kI32, Shape{4})), "");
}

// The block-wise scan finds the first non-finite value wherever it lies: in any block, at a
// block's edges, in a short tail, and before a later one; extreme finite values pass.
TEST(TrainSession, NonFiniteScanFindsTheFirstOffendingElementAnywhere) {
  const float kinds[] = {std::numeric_limits<float>::quiet_NaN(),
                         std::numeric_limits<float>::infinity(),
                         -std::numeric_limits<float>::infinity()};
  for (size_t n : {size_t{0}, size_t{1}, size_t{255}, size_t{256}, size_t{257}, size_t{700}}) {
    std::vector<float> x(n);
    for (size_t i = 0; i < n; ++i) {
      // finite extremes: the largest, the smallest normal, a denormal, signed zeros
      const float finite[] = {std::numeric_limits<float>::max(),
                              -std::numeric_limits<float>::max(),
                              std::numeric_limits<float>::min(),
                              std::numeric_limits<float>::denorm_min(),
                              -0.0f,
                              0.0f,
                              1.5f};
      x[i] = finite[i % 7];
    }
    EXPECT_EQ(train::first_non_finite(x.data(), n), n) << "n " << n;
    for (size_t at = 0; at < n; ++at) {
      for (float bad : kinds) {
        std::vector<float> y = x;
        y[at] = bad;
        if (at + 3 < n) y[at + 3] = kinds[0];  // a later one does not hide the first
        ASSERT_EQ(train::first_non_finite(y.data(), n), at) << "n " << n << " at " << at;
      }
    }
  }
  Tensor t(DType::kF32, Shape{600});
  for (size_t i = 0; i < 600; ++i) t.f32()[i] = 0.25f * static_cast<float>(i);
  t.f32()[513] = -std::numeric_limits<float>::infinity();
  EXPECT_EQ(train::describe_non_finite(t), "-inf at element 513");
}

// Rewrites the JSON header of checkpoint `path`, replacing `from` by `to`, with a valid
// length and checksum: what a crafted file looks like to the reader.
void rewrite_header(const std::string& path, const std::string& from, const std::string& to) {
  std::ifstream in(path, std::ios::binary);
  const std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  uint64_t hlen = 0;
  std::memcpy(&hlen, all.data() + 8, 8);
  std::string header = all.substr(16, hlen);
  const size_t at = header.find(from);
  ASSERT_NE(at, std::string::npos) << header;
  header.replace(at, from.size(), to);
  const uint64_t new_len = header.size(), sum = XXH64(header.data(), header.size(), 0);
  std::string out = all.substr(0, 8);
  out.append(reinterpret_cast<const char*>(&new_len), 8);
  out += header;
  out.append(reinterpret_cast<const char*>(&sum), 8);
  out += all.substr(16 + hlen + 8);
  std::ofstream(path, std::ios::binary | std::ios::trunc) << out;
}

TEST(Checkpoint, RefusesACraftedShapeBeforeAllocatingIt) {
  TempDir tmp;
  StateDict d;
  d.tensors["resources.actor.w0"] = Tensor(DType::kF32, Shape{1, 1});
  const std::string path = (tmp.path / "crafted.ckpt").string();
  // [2^40, 1] (4 TiB) over the 4 stored bytes: refused by name, not allocated.
  ASSERT_TRUE(train::write_checkpoint(path, d).ok());
  rewrite_header(path, "\"shape\":[1,1]", "\"shape\":[1099511627776,1]");
  auto r = train::read_checkpoint(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find(path), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("tensor 'resources.actor.w0' of shape [1099511627776, 1] "
                                      "does not match its 4 stored bytes"),
            std::string::npos)
      << r.status().message();
  // Rank 7 (Shape holds at most 6 dims) must not load as a silently shortened shape.
  ASSERT_TRUE(train::write_checkpoint(path, d).ok());
  rewrite_header(path, "\"shape\":[1,1]", "\"shape\":[1,1,1,1,1,1,1]");
  r = train::read_checkpoint(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("tensor 'resources.actor.w0' has rank 7, more than 6"),
            std::string::npos)
      << r.status().message();
}

// No byte of a checkpoint goes unchecked: the padding after a tensor, which no checksum covers,
// must be zero; tensors must follow each other in the writer's layout (a crafted header cannot
// make two entries share bytes); nothing may follow the last tensor.
TEST(Checkpoint, RefusesNonzeroPaddingOverlappingTensorsAndSpareData) {
  TempDir tmp;
  StateDict d;
  d.tensors["a"] = Tensor(DType::kF32, Shape{3});  // 12 bytes, then 52 of padding
  d.tensors["b"] = Tensor(DType::kI32, Shape{2});
  const std::string path = (tmp.path / "layout.ckpt").string();
  auto refused_with = [&](const std::string& why) {
    auto r = train::read_checkpoint(path);
    ASSERT_FALSE(r.ok()) << why;
    EXPECT_NE(r.status().message().find(path), std::string::npos) << r.status().message();
    EXPECT_NE(r.status().message().find(why), std::string::npos) << r.status().message();
  };
  ASSERT_TRUE(train::write_checkpoint(path, d).ok());
  ASSERT_TRUE(train::read_checkpoint(path).ok());
  {
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    char len[8];
    f.read(len, 8);
    f.read(len, 8);
    uint64_t hlen = 0;
    std::memcpy(&hlen, len, 8);
    f.seekp(static_cast<std::streamoff>(16 + hlen + 8 + 20));  // in the padding after 'a'
    f.put('\x01');
  }
  refused_with("nonzero padding byte at data offset 20 after tensor 'a'");

  ASSERT_TRUE(train::write_checkpoint(path, d).ok());
  rewrite_header(path, "\"offset\":64", "\"offset\":0");
  refused_with("tensor 'b' at offset 0, expected 64");

  ASSERT_TRUE(train::write_checkpoint(path, d).ok());
  rewrite_header(path, "\"data_bytes\":128", "\"data_bytes\":192");
  std::ofstream(path, std::ios::binary | std::ios::app) << std::string(64, '\0');
  refused_with("the data section has 64 bytes after the last tensor");
}

// Sets element 0 of every f32 tensor of resource `res` whose name starts with `prefix` to NaN.
void poison(TrainSession& s, const std::string& res, const std::string& prefix) {
  Resource* r = s.runtime().resource(res);
  ASSERT_NE(r, nullptr);
  StateDict d;
  ASSERT_TRUE(r->save_state(d).ok());
  int n = 0;
  for (auto& [name, t] : d.tensors)
    if (name.rfind(prefix, 0) == 0 && t.dtype() == DType::kF32 && t.numel() > 0) {
      t.f32()[0] = std::numeric_limits<float>::quiet_NaN();
      ++n;
    }
  ASSERT_GT(n, 0) << res << " has no f32 tensor " << prefix;
  ASSERT_TRUE(r->load_state(d).ok());
}

// Item 3 / row 10 of issue 13: non-finite values stop run_episode at once, naming node, port or
// tensor and tick. NaN actor weights: the act node's output in the first step tick. A NaN in
// the actor's optimiser state: the actor's tensors after the update by update_actor (the losses
// of that update are still finite). Without the check both episodes "succeed".
TEST(TrainSession, NonFiniteValuesStopTheEpisodeNamingNodeTensorAndTick) {
  const std::vector<std::string> one_step = {"resources.actor.params.epochs=1",
                                             "resources.actor.params.minibatches=1"};
  {
    auto s = session_of("mappo_smoke.json", 1, one_step);
    ASSERT_NE(s, nullptr);
    ASSERT_TRUE(s->run_episode().ok());
    const int64_t ticks = s->runtime().ticks();
    poison(*s, "actor", "params/");
    Status st = s->run_episode();
    ASSERT_FALSE(st.ok());
    EXPECT_NE(st.message().find("numerical fault: node 'act' of graph 'step' output '"),
              std::string::npos)
        << st.message();
    EXPECT_NE(st.message().find("holds nan at element "), std::string::npos) << st.message();
    // curriculum, reset, then the first step tick.
    EXPECT_NE(st.message().find("at tick " + std::to_string(ticks + 2) +
                                " (schedule episode 1, graph 'step' step 0)"),
              std::string::npos)
        << st.message();
    EXPECT_EQ(s->next_episode(), 1);  // the faulty episode does not count
  }
  {
    auto s = session_of("mappo_smoke.json", 1, one_step);
    ASSERT_NE(s, nullptr);
    poison(*s, "actor", "opt/m/");
    Status st = s->run_episode();
    ASSERT_FALSE(st.ok());
    EXPECT_NE(st.message().find("numerical fault: resource 'actor' tensor '"), std::string::npos)
        << st.message();
    EXPECT_NE(st.message().find("after an update by node 'update_actor' at tick "),
              std::string::npos)
        << st.message();
    EXPECT_NE(st.message().find("graph 'update' step 0"), std::string::npos) << st.message();
  }
  // The same faults pass silently without the check: what it protects against.
  LoadResult r = load_shipped("mappo_smoke.json", one_step);
  ASSERT_TRUE(r.ok());
  train::SessionOptions off;
  off.threads = 1;
  off.check_finite = false;
  auto unchecked = TrainSession::create(r.pipeline, off);
  ASSERT_TRUE(unchecked.ok());
  poison(*unchecked.value(), "actor", "opt/m/");
  EXPECT_TRUE(unchecked.value()->run_episode().ok());
}

// The graph-level swap: IPPO trains two episodes, swaps to MAPPO at the boundary (the actor's
// weights carried bit for bit, the critic rebuilt), and trains on.
TEST(TrainSessionSwap, IppoToMappoKeepsTheActorBitwiseAndRebuildsTheCritic) {
  auto s = session_of("ippo_smoke.json");
  ASSERT_NE(s, nullptr);
  ASSERT_TRUE(s->run_episode().ok());
  ASSERT_TRUE(s->run_episode().ok());
  StateDict actor_before, critic_before;
  ASSERT_TRUE(s->runtime().resource("actor")->save_state(actor_before).ok());
  ASSERT_TRUE(s->runtime().resource("critic")->save_state(critic_before).ok());
  auto lines = train::swap_plugin(*s, PipelineEnv::get().loader, "ippo", "mappo");
  ASSERT_TRUE(lines.ok()) << lines.status().message();
  bool actor_kept = false, critic_rebuilt = false;
  for (const auto& l : lines.value()) {
    const std::string t = l.text();
    if (t.find("resource 'actor'") == 0 && t.find("kept (state carried)") != std::string::npos)
      actor_kept = true;
    if (t.find("resource 'critic'") == 0 && t.find("rebuilt") != std::string::npos)
      critic_rebuilt = true;
  }
  EXPECT_TRUE(actor_kept);
  EXPECT_TRUE(critic_rebuilt);
  StateDict actor_after, critic_after;
  ASSERT_TRUE(s->runtime().resource("actor")->save_state(actor_after).ok());
  ASSERT_TRUE(s->runtime().resource("critic")->save_state(critic_after).ok());
  EXPECT_TRUE(same_tensors(actor_before, actor_after));
  EXPECT_EQ(actor_before.ints, actor_after.ints);
  EXPECT_EQ(critic_after.strings.at("critic_kind"), "centralised");
  EXPECT_FALSE(same_tensors(critic_before, critic_after));
  // The optimiser-step count goes on across the rebuild.
  EXPECT_EQ(critic_after.ints.at("gradient_steps"), critic_before.ints.at("gradient_steps"));
  while (!s->done()) {
    Status st = s->run_episode();
    ASSERT_TRUE(st.ok()) << st.message();
  }
  StateDict actor_trained;
  ASSERT_TRUE(s->runtime().resource("actor")->save_state(actor_trained).ok());
  EXPECT_FALSE(same_tensors(actor_after, actor_trained));

  // The renamed pipeline validates and names only mappo entries.
  const nlohmann::json j =
      train::rename_plugin(s->pipeline().canonical, "ippo", "mappo", &PipelineEnv::get().registry);
  const std::string text = j.dump();
  EXPECT_EQ(text.find("\"ippo."), std::string::npos);
  EXPECT_NE(text.find("\"mappo.critic\""), std::string::npos);
  LoadOptions lo;
  lo.load_plugin = PipelineEnv::get().loader.pipeline_hook();
  LoadResult r = load_pipeline_json(j, PipelineEnv::get().registry, lo);
  EXPECT_TRUE(r.ok()) << diagnostics_text(r);
}

}  // namespace
}  // namespace mf::test
