// The float GEMM of gemm.h, written once over Google Highway and compiled for every x86 target
// Highway knows (SSE4, AVX2, AVX-512), the best one the CPU has chosen at run time. This file is
// compiled for x86-64-v2 whatever the project's -march, so the binary holds every target.
//
// Same bits on every target. Each element of C is computed by one fixed sequence of operations,
// whatever the vector width or the register tile it falls in:
//   acc = 0; for p = 0 .. K-1: acc = fma(A'(i, p), B(p, j), acc)   (fused, in order of p)
//   C = acc + C                       with accumulate
//   C = max(acc + bias_j (or + 0), 0) otherwise (ReLU as x86's max: NaN and -0 give +0)
// Lanes never mix, so a 16-lane AVX-512 vector, an 8-lane AVX2 vector and the scalar loop agree
// exactly; on AVX-512 these are the operations (and bits) of the hand-unrolled kernel this file
// replaced. Targets without a hardware FMA (SSE4) run the scalar loop with std::fma, which rounds
// once like the instruction: identical bits, at scalar speed. Two shapes keep the special order
// they always had, identically on every target: K = 0 (bias then std::max) and the transposed
// narrow case below.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "operators/nn/gemm_kernels.cc"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "operators/nn/gemm_kernels.h"

HWY_BEFORE_NAMESPACE();
namespace mf::nn::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

struct GemmArgs {
  const float* bias;
  bool acc;
  bool relu;
};

// x86's max(v, 0): v if v > 0, else +0 (also for NaN and -0), as the vector max below.
inline float relu_like_max_ps(float v) {
  return v > 0.0f ? v : 0.0f;
}

// One element's epilogue, for the scalar path.
inline void store_scalar(float* dst, float acc, float bias, const GemmArgs& g) {
  if (g.acc) {
    *dst = acc + *dst;
  } else {
    const float v = acc + bias;
    *dst = g.relu ? relu_like_max_ps(v) : v;
  }
}

// C[rows x cols] block by scalar loops: the reference order, used where MulAdd is not fused.
void tile_scalar(int rows, int cols, int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap,
                 const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc,
                 const float* bias, const GemmArgs& g) {
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      float acc = 0.0f;
      for (int p = 0; p < K; ++p) acc = std::fma(A[i * sai + p * sap], B[p * ldb + j], acc);
      store_scalar(C + i * ldc + j, acc, bias ? bias[j] : 0.0f, g);
    }
}

// Highway's MulAdd is one fused instruction from AVX2 up (Highway's AVX2 target requires FMA);
// on SSSE3/SSE4 it is a multiply then an add, which would round twice.
#if HWY_ARCH_X86 && HWY_TARGET <= HWY_AVX2
constexpr bool kFusedMulAdd = true;
#else
constexpr bool kFusedMulAdd = false;
#endif

using D = hn::ScalableTag<float>;
using V = hn::Vec<D>;
using M = hn::Mask<D>;

// Register tile: MR rows x NV vectors. AVX-512 has 32 registers: 6 x 4 accumulators + 4 B
// vectors + 1 broadcast; AVX2 has 16: 6 x 2 + 2 + 1.
constexpr int kMr = 6;
constexpr int kNvMax = HWY_MAX_BYTES >= 64 ? 4 : 2;

// Vector v of a row of B, of the bias or of C: the tile's last vector masked to its columns.
template <int NV, bool kMasked>
HWY_INLINE V load_vec(const float* p, int v, size_t L, const M tail_mask) {
  const D d;
  return kMasked && v == NV - 1 ? hn::MaskedLoad(tail_mask, d, p + v * L) : hn::LoadU(d, p + v * L);
}

// The epilogue of one accumulator vector (vector v of its row, at dst).
template <int NV, bool kMasked>
HWY_INLINE void store_vec(float* dst, V out, int v, size_t L, const M tail_mask, const float* bias,
                          const GemmArgs& g) {
  const D d;
  const V zero = hn::Zero(d);
  const bool last = kMasked && v == NV - 1;
  const V add = g.acc ? (last ? hn::MaskedLoad(tail_mask, d, dst) : hn::LoadU(d, dst))
                      : (bias ? load_vec<NV, kMasked>(bias, v, L, tail_mask) : zero);
  out = hn::Add(out, add);
  if (!g.acc && g.relu) out = hn::Max(out, zero);
  if (last) {
    hn::BlendedStore(out, tail_mask, d, dst);
  } else {
    hn::StoreU(out, d, dst);
  }
}

// The accumulators are named variables, not an array: GCC keeps an array of vectors in
// registers but also stores it back to the stack on every iteration of the p loop (24 stores per
// 24 FMAs), which halves the kernel's speed. Unused rows and vectors compile away.
#define MF_TILE_ROW(r) V c##r##0 = zero, c##r##1 = zero, c##r##2 = zero, c##r##3 = zero;
#define MF_TILE_FMA(r)                                          \
  if constexpr (MR > r) {                                       \
    const V x = hn::Set(d, a[r * sai]);                         \
    c##r##0 = hn::MulAdd(x, b0, c##r##0);                       \
    if constexpr (NV > 1) c##r##1 = hn::MulAdd(x, b1, c##r##1); \
    if constexpr (NV > 2) c##r##2 = hn::MulAdd(x, b2, c##r##2); \
    if constexpr (NV > 3) c##r##3 = hn::MulAdd(x, b3, c##r##3); \
  }
#define MF_TILE_STORE(r, v)       \
  if constexpr (MR > r && NV > v) \
    store_vec<NV, kMasked>(C + r * ldc + v * L, c##r##v, v, L, tail_mask, bias, g);

template <int MR, int NV, bool kMasked>
HWY_NOINLINE void tile(int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap,
                       const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc,
                       size_t tail, const float* bias, const GemmArgs& g) {
  const D d;
  const size_t L = hn::Lanes(d);
  const M tail_mask = hn::FirstN(d, tail);
  const V zero = hn::Zero(d);
  MF_TILE_ROW(0)
  MF_TILE_ROW(1)
  MF_TILE_ROW(2) MF_TILE_ROW(3) MF_TILE_ROW(4) MF_TILE_ROW(5) for (int p = 0; p < K; ++p) {
    const float* b = B + p * ldb;
    const V b0 = load_vec<NV, kMasked>(b, 0, L, tail_mask);
    const V b1 = NV > 1 ? load_vec<NV, kMasked>(b, 1, L, tail_mask) : zero;
    const V b2 = NV > 2 ? load_vec<NV, kMasked>(b, 2, L, tail_mask) : zero;
    const V b3 = NV > 3 ? load_vec<NV, kMasked>(b, 3, L, tail_mask) : zero;
    const float* a = A + p * sap;
    MF_TILE_FMA(0) MF_TILE_FMA(1) MF_TILE_FMA(2) MF_TILE_FMA(3) MF_TILE_FMA(4) MF_TILE_FMA(5)
  }
  MF_TILE_STORE(0, 0)
  MF_TILE_STORE(1, 0)
  MF_TILE_STORE(2, 0)
  MF_TILE_STORE(3, 0) MF_TILE_STORE(4, 0) MF_TILE_STORE(5, 0) MF_TILE_STORE(0, 1)
      MF_TILE_STORE(1, 1) MF_TILE_STORE(2, 1) MF_TILE_STORE(3, 1) MF_TILE_STORE(4, 1)
          MF_TILE_STORE(5, 1) MF_TILE_STORE(0, 2) MF_TILE_STORE(1, 2) MF_TILE_STORE(2, 2)
              MF_TILE_STORE(3, 2) MF_TILE_STORE(4, 2) MF_TILE_STORE(5, 2) MF_TILE_STORE(0, 3)
                  MF_TILE_STORE(1, 3) MF_TILE_STORE(2, 3) MF_TILE_STORE(3, 3) MF_TILE_STORE(4, 3)
                      MF_TILE_STORE(5, 3)
}
#undef MF_TILE_ROW
#undef MF_TILE_FMA
#undef MF_TILE_STORE

using TileFn = void (*)(int, const float*, std::ptrdiff_t, std::ptrdiff_t, const float*,
                        std::ptrdiff_t, float*, std::ptrdiff_t, size_t, const float*,
                        const GemmArgs&);

// kMasked: the last vector is partial. Masked loads and stores cost nothing extra on AVX-512
// but are slow on AVX2 (vmaskmovps), so a tile whose columns fill its vectors uses plain ones.
template <int MR, bool kMasked>
constexpr TileFn tile_for(int nv) {
  if constexpr (kNvMax == 4) {
    constexpr TileFn row[4] = {tile<MR, 1, kMasked>, tile<MR, 2, kMasked>, tile<MR, 3, kMasked>,
                               tile<MR, 4, kMasked>};
    return row[nv - 1];
  } else {
    constexpr TileFn row[2] = {tile<MR, 1, kMasked>, tile<MR, 2, kMasked>};
    return row[nv - 1];
  }
}

template <bool kMasked>
TileFn tile_with(int mr, int nv) {
  switch (mr) {
    case 1:
      return tile_for<1, kMasked>(nv);
    case 2:
      return tile_for<2, kMasked>(nv);
    case 3:
      return tile_for<3, kMasked>(nv);
    case 4:
      return tile_for<4, kMasked>(nv);
    case 5:
      return tile_for<5, kMasked>(nv);
    default:
      return tile_for<6, kMasked>(nv);
  }
}

TileFn tile_table(int mr, int nv, bool masked) {
  return masked ? tile_with<true>(mr, nv) : tile_with<false>(mr, nv);
}

void blocks(int M_, int N, int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap,
            const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, const GemmArgs& g) {
  if constexpr (!kFusedMulAdd) {
    tile_scalar(M_, N, K, A, sai, sap, B, ldb, C, ldc, g.bias, g);
    return;
  } else {
    const int L = static_cast<int>(hn::Lanes(D()));
    const int width = kNvMax * L;
    for (int j0 = 0; j0 < N; j0 += width) {
      const int nj = std::min(width, N - j0);
      const int nv = (nj + L - 1) / L;
      const size_t tail = static_cast<size_t>(nj - L * (nv - 1));
      const bool masked = tail < static_cast<size_t>(L);
      const float* Bj = B + j0;
      const float* bj = g.bias ? g.bias + j0 : nullptr;
      int i0 = 0;
      for (; i0 + kMr <= M_; i0 += kMr)
        tile_table(kMr, nv, masked)(K, A + i0 * sai, sai, sap, Bj, ldb, C + i0 * ldc + j0, ldc,
                                    tail, bj, g);
      if (i0 < M_)
        tile_table(M_ - i0, nv, masked)(K, A + i0 * sai, sai, sap, Bj, ldb, C + i0 * ldc + j0, ldc,
                                        tail, bj, g);
    }
  }
}

// Narrow C with A' given as a transpose (sai == 1, e.g. dW = X^T G for a 5-wide layer): a
// 1-vector tile is bound by broadcasts, so compute C^T = B^T A'^T (A'^T is row-major) with wide
// tiles into stack scratch and transpose it into C. The condition is the same on every target
// (the scratch adds + 0 and uses std::max), so the bits are too. A function of its own, so that
// only this case pays for the 32 KiB frame (probed page by page).
constexpr int kMaxScratch = 16 * 512;
HWY_NOINLINE void transposed_narrow(int M_, int N, int K, const float* A, std::ptrdiff_t sap,
                                    const float* B, std::ptrdiff_t ldb, float* C,
                                    std::ptrdiff_t ldc, bool acc, const float* bias, bool relu) {
  alignas(64) float ct[kMaxScratch];
  blocks(N, M_, K, B, 1, ldb, A, sap, ct, M_, GemmArgs{nullptr, false, false});
  for (int i = 0; i < M_; ++i)
    for (int j = 0; j < N; ++j) {
      float v = ct[j * M_ + i];
      if (acc) {
        C[i * ldc + j] += v;
      } else {
        v += bias ? bias[j] : 0.0f;
        C[i * ldc + j] = relu ? std::max(v, 0.0f) : v;
      }
    }
}

void GemmF32(int M_, int N, int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap,
             const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, bool acc,
             const float* bias, bool relu) {
  if (M_ == 0 || N == 0) return;
  if (K == 0) {
    if (acc) return;
    for (int i = 0; i < M_; ++i)
      for (int j = 0; j < N; ++j) {
        const float v = bias ? bias[j] : 0.0f;
        C[i * ldc + j] = relu ? std::max(v, 0.0f) : v;
      }
    return;
  }
  if (N <= 16 && sai == 1 && M_ >= 32 && M_ * N <= kMaxScratch) {
    transposed_narrow(M_, N, K, A, sap, B, ldb, C, ldc, acc, bias, relu);
    return;
  }
  blocks(M_, N, K, A, sai, sap, B, ldb, C, ldc, GemmArgs{bias, acc, relu});
}

int64_t KernelTarget() {
  return HWY_TARGET;
}

// The FMA throughput probe of `marlflow bench nn`: the GEMM's inner operation (a fused
// multiply-add of full vectors, or on targets without one the scalar std::fma of tile_scalar)
// in 12 independent chains, enough to hide the latency on two FMA pipes. It returns a sum of
// the chains so that they are not optimised away.
float FmaProbeF32(int64_t iters, float xs, float ys) {
  if constexpr (!kFusedMulAdd) {
    float c[12] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};  // distinct, as below
    for (int64_t k = 0; k < iters; ++k)
      for (float& ci : c) ci = std::fma(xs, ci, ys);
    float sum = 0.0f;
    for (float ci : c) sum += ci;
    return sum;
  } else {
    const D d;
    const V x = hn::Set(d, xs), y = hn::Set(d, ys);
    // Named variables, not an array (which GCC spills, see MF_TILE_ROW); distinct starting values,
    // since identical chains would be computed once.
    V c0 = hn::Set(d, 0.0f), c1 = hn::Set(d, 1.0f), c2 = hn::Set(d, 2.0f), c3 = hn::Set(d, 3.0f),
      c4 = hn::Set(d, 4.0f), c5 = hn::Set(d, 5.0f), c6 = hn::Set(d, 6.0f), c7 = hn::Set(d, 7.0f),
      c8 = hn::Set(d, 8.0f), c9 = hn::Set(d, 9.0f), c10 = hn::Set(d, 10.0f),
      c11 = hn::Set(d, 11.0f);
    for (int64_t k = 0; k < iters; ++k) {
      c0 = hn::MulAdd(x, c0, y);
      c1 = hn::MulAdd(x, c1, y);
      c2 = hn::MulAdd(x, c2, y);
      c3 = hn::MulAdd(x, c3, y);
      c4 = hn::MulAdd(x, c4, y);
      c5 = hn::MulAdd(x, c5, y);
      c6 = hn::MulAdd(x, c6, y);
      c7 = hn::MulAdd(x, c7, y);
      c8 = hn::MulAdd(x, c8, y);
      c9 = hn::MulAdd(x, c9, y);
      c10 = hn::MulAdd(x, c10, y);
      c11 = hn::MulAdd(x, c11, y);
    }
    const V s = hn::Add(hn::Add(hn::Add(hn::Add(c0, c1), hn::Add(c2, c3)),
                                hn::Add(hn::Add(c4, c5), hn::Add(c6, c7))),
                        hn::Add(hn::Add(c8, c9), hn::Add(c10, c11)));
    return hn::GetLane(hn::SumOfLanes(d, s));
  }
}

// Multiply-adds per iteration of FmaProbeF32.
int64_t FmaProbeMacsPerIter() {
  return kFusedMulAdd ? 12 * static_cast<int64_t>(hn::Lanes(D())) : 12;
}

}  // namespace mf::nn::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace mf::nn::kernels {

HWY_EXPORT(GemmF32);
HWY_EXPORT(KernelTarget);
HWY_EXPORT(FmaProbeF32);
HWY_EXPORT(FmaProbeMacsPerIter);

void gemm_f32(int M, int N, int K, const float* A, std::ptrdiff_t sai, std::ptrdiff_t sap,
              const float* B, std::ptrdiff_t ldb, float* C, std::ptrdiff_t ldc, bool accumulate,
              const float* bias, bool relu) {
  HWY_DYNAMIC_DISPATCH(GemmF32)(M, N, K, A, sai, sap, B, ldb, C, ldc, accumulate, bias, relu);
}

int64_t chosen_target() {
  return HWY_DYNAMIC_DISPATCH(KernelTarget)();
}

int64_t compiled_targets() {
  return HWY_TARGETS;
}

float fma_probe(int64_t iters, float x, float y) {
  return HWY_DYNAMIC_DISPATCH(FmaProbeF32)(iters, x, y);
}

int64_t fma_probe_macs_per_iter() {
  return HWY_DYNAMIC_DISPATCH(FmaProbeMacsPerIter)();
}

}  // namespace mf::nn::kernels
#endif
