// Counts every heap allocation (global operator new in all its forms, and malloc/calloc/realloc
// through glibc's __libc_* entry points) while a warmed-up training step and the forward-only
// path run: after the first step nothing may allocate.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

#include "operators/nn/modules.h"
#include "operators/nn/optim.h"
#include "operators/nn/tape.h"

// The replacements below pair new with free on purpose.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<long> g_allocs{0};
std::atomic<bool> g_counting{false};
void note() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

// A sanitizer's runtime owns malloc (GCC says so with __SANITIZE_ADDRESS__, Clang through
// __has_feature): replacing it there breaks the runtime, so only operator new is counted.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define MF_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define MF_SANITIZED 1
#endif
#endif
#if !defined(MF_SANITIZED) && defined(__GLIBC__)
#define MF_COUNT_MALLOC 1
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* malloc(size_t n) {
  note();
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
  note();
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  note();
  return __libc_realloc(p, n);
}
}
#endif

void* operator new(size_t n) {
  note();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](size_t n) {
  return operator new(n);
}
void* operator new(size_t n, std::align_val_t a) {
  note();
  size_t al = static_cast<size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void* operator new[](size_t n, std::align_val_t a) {
  return operator new(n, a);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, size_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, size_t, std::align_val_t) noexcept {
  std::free(p);
}

namespace mf::nn {
namespace {

TEST(NoAllocation, CounterSeesAllocations) {
  g_allocs = 0;
  g_counting = true;
  auto* v = new std::vector<float>(100);
  void* m = std::malloc(64);
  g_counting = false;
  std::free(m);
  delete v;
#ifdef MF_COUNT_MALLOC
  EXPECT_GE(g_allocs.load(), 3);
#else
  EXPECT_GE(g_allocs.load(), 2);
#endif
}

TEST(NoAllocation, MlpTrainingStepAndForwardPathAfterTheFirstStep) {
  ParamStore<float> store;
  auto key = rng::StreamKey::make(1, rng::stream_id("alloc"), 0, 0);
  Mlp<float> mlp(store, "mlp", MlpConfig{18, {64, 64}, 5, Act::kRelu}, key);
  Adam<float> adam(store, AdamConfig{});
  Tape<float> tape;
  Workspace<float> ws;
  Mat<float> x(192, 18), mask = Mat<float>::Ones(192, 5);
  for (int i = 0; i < 192; ++i)
    for (int j = 0; j < 18; ++j) x(i, j) = std::sin(0.37f * static_cast<float>(i * 18 + j));
  std::vector<int32_t> labels(192);
  for (int i = 0; i < 192; ++i) labels[i] = i % 5;
  auto step = [&](int rows) {
    tape.reset();
    Var xs = tape.view(x.data(), rows, 18);
    Var logits = mlp.forward(tape, xs);
    std::span<const int32_t> lab(labels.data(), static_cast<size_t>(rows));
    Var lp = tape.categorical_log_prob(logits, lab, tape.view(mask.data(), rows, 5));
    Var ent = tape.categorical_entropy(logits);
    Var loss =
        tape.add(tape.cross_entropy(logits, lab), tape.scale(tape.mean(tape.add(lp, ent)), -0.01f));
    tape.backward(loss);
    clip_grad_norm(store, 0.5);
    adam.step();
    return mlp.infer(CMatMap<float>(x.data(), rows, 18), ws)(0, 0);
  };
  step(192);  // first use allocates
  g_allocs = 0;
  g_counting = true;
  float sink = 0;
  for (int i = 0; i < 5; ++i) sink += step(192);
  for (int i = 0; i < 5; ++i) sink += step(96);  // smaller batches reuse the same buffers
  g_counting = false;
  EXPECT_EQ(g_allocs.load(), 0);
  EXPECT_TRUE(std::isfinite(sink));
}

// The GACRL-style path: conv1d encoder, Gaussian reparameterisation + KL, Gumbel-Softmax
// messages aggregated over an edge list with segment ops, layer norm and a GRU cell.
TEST(NoAllocation, VaeAndMessagePassingStepAfterTheFirstStep) {
  ParamStore<float> store;
  auto key = rng::StreamKey::make(2, rng::stream_id("alloc"), 0, 0);
  Conv1dEncoderConfig cc;
  cc.length = 18;
  cc.layers = {{8, 3, 1, 1}, {16, 3, 2, 1}};
  cc.out = 32;
  Conv1dEncoder<float> enc(store, "enc", cc, key);
  Mlp<float> dec(store, "dec", MlpConfig{16, {64}, 18, Act::kRelu}, key);
  Linear<float> msg(store, "msg", 16, 8, Init{}, key);
  LayerNorm<float> ln(store, "ln", 8);
  GruCell<float> gru(store, "gru", 8, 16, key);
  Adam<float> adam(store, AdamConfig{});
  Tape<float> tape;
  Workspace<float> ws;
  const int n = 96, edges = 192;
  Mat<float> obs(n, 18), h(n, 16);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < 18; ++j) obs(i, j) = std::cos(0.11f * static_cast<float>(i * 18 + j));
    for (int j = 0; j < 16; ++j) h(i, j) = 0.1f * std::sin(static_cast<float>(i + j));
  }
  std::vector<int32_t> src(edges), dst(edges);
  for (int e = 0; e < edges; ++e) {
    src[e] = (e * 7) % n;
    dst[e] = (e * 13 + 1) % n;
  }
  Mat<float> hout(n, 16), gin = Mat<float>::Constant(n, 8, 0.25f);
  auto step = [&](uint64_t t) {
    tape.reset();
    Var x = tape.view(obs.data(), n, 18);
    Var stats = enc.forward(tape, x);
    Var mu = tape.slice_cols(stats, 0, 16), lv = tape.slice_cols(stats, 16, 16);
    auto k = rng::StreamKey::make(2, rng::stream_id("alloc.eps"), 0, t);
    Var z = tape.gaussian_sample(mu, lv, k);
    Var recon = tape.mse_loss(dec.forward(tape, z), x);
    Var kl = tape.mean(tape.gaussian_kl_std(mu, lv));
    Var m = tape.gumbel_softmax(msg.forward(tape, z), 0.5f, true, k, 7);
    Var on_edges = tape.gather_rows(m, src);
    Var score = tape.segment_softmax(tape.sum_cols(on_edges), dst, n);
    Var agg = tape.add(tape.segment_mean(tape.mul_col(on_edges, score), dst, n),
                       tape.segment_sum(on_edges, dst, n));
    Var hn = gru.forward(tape, ln.forward(tape, agg), tape.view(h.data(), n, 16));
    Var loss = tape.add(tape.add(recon, tape.scale(kl, 1e-3f)), tape.huber_loss(hn, z));
    tape.backward(loss);
    clip_grad_norm(store, 1.0);
    adam.step();
    enc.infer(obs, ws);
    gru.infer(CMatMap<float>(gin.data(), n, 8), CMatMap<float>(h.data(), n, 16),
              MatMap<float>(hout.data(), n, 16), ws);
    return tape.scalar(loss);
  };
  step(0);
  g_allocs = 0;
  g_counting = true;
  float sink = 0;
  for (uint64_t t = 1; t < 6; ++t) sink += step(t);
  g_counting = false;
  EXPECT_EQ(g_allocs.load(), 0);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace mf::nn
