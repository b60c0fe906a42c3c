#include "operators/nn/init.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "base/portable_math.h"

namespace mf::nn {

namespace {
double normal(rng::StreamKey key, uint64_t i, uint64_t j) {
  double u1 = key.uniform(i, j, 0), u2 = key.uniform(i, j, 1);
  return std::sqrt(-2.0 * pmath::log(1.0 - u1)) * pmath::cos_2pi(u2);
}

// The Q of A = QR with R's diagonal made positive (the unique orthonormal basis of A's columns
// that Gram-Schmidt would give), by Householder reflections in plain loops: every sum in a fixed
// serial order and no fused multiply-add, so the same bits on every CPU and build (a library QR
// blocks and vectorises by the build's SIMD width). a: row-major m x n, m >= n, overwritten.
void orthonormalise(std::vector<double>& a, Eigen::Index m, Eigen::Index n) {
  auto at = [&](Eigen::Index i, Eigen::Index j) -> double& { return a[i * n + j]; };
  std::vector<double> vs(static_cast<size_t>(m) * n, 0.0), beta(n, 0.0), sign(n, 1.0);
  for (Eigen::Index j = 0; j < n; ++j) {
    double norm2 = 0.0;
    for (Eigen::Index i = j; i < m; ++i) norm2 += at(i, j) * at(i, j);
    const double alpha = at(j, j) >= 0.0 ? -std::sqrt(norm2) : std::sqrt(norm2);  // R(j, j)
    sign[j] = alpha < 0.0 ? -1.0 : 1.0;
    double* v = vs.data() + j * m;  // v = a(j:, j) - alpha e_j, zero above j
    double vv = 0.0;
    for (Eigen::Index i = j; i < m; ++i) {
      v[i] = at(i, j) - (i == j ? alpha : 0.0);
      vv += v[i] * v[i];
    }
    beta[j] = vv > 0.0 ? 2.0 / vv : 0.0;  // H_j = I - beta v v'
    for (Eigen::Index k = j; k < n; ++k) {
      double s = 0.0;
      for (Eigen::Index i = j; i < m; ++i) s += v[i] * at(i, k);
      for (Eigen::Index i = j; i < m; ++i) at(i, k) -= beta[j] * s * v[i];
    }
  }
  // Q = H_0 ... H_(n-1) applied to the first n columns of the identity.
  std::fill(a.begin(), a.end(), 0.0);
  for (Eigen::Index j = 0; j < n; ++j) at(j, j) = 1.0;
  for (Eigen::Index j = n - 1; j >= 0; --j) {
    const double* v = vs.data() + j * m;
    for (Eigen::Index k = 0; k < n; ++k) {
      double s = 0.0;
      for (Eigen::Index i = j; i < m; ++i) s += v[i] * at(i, k);
      for (Eigen::Index i = j; i < m; ++i) at(i, k) -= beta[j] * s * v[i];
    }
  }
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index j = 0; j < n; ++j) at(i, j) *= sign[j];
}
}  // namespace

double gain_for(Act act) {
  switch (act) {
    case Act::kRelu:
      return std::sqrt(2.0);
    case Act::kTanh:
      return 5.0 / 3.0;
    default:
      return 1.0;
  }
}

rng::StreamKey init_key(rng::StreamKey key, std::string_view name) {
  return rng::StreamKey{rng::mix64(key.base ^ rng::stream_id(name))};
}

template <class T>
void init_tensor(MatMap<T> w, const Init& init, rng::StreamKey key) {
  const Eigen::Index r = w.rows(), c = w.cols();
  switch (init.kind) {
    case InitKind::kZeros:
      w.setZero();
      return;
    case InitKind::kOnes:
      w.setOnes();
      return;
    case InitKind::kXavierUniform: {
      double a = init.gain * std::sqrt(6.0 / static_cast<double>(std::max<Eigen::Index>(r + c, 1)));
      for (Eigen::Index i = 0; i < r; ++i)
        for (Eigen::Index j = 0; j < c; ++j)
          w(i, j) = static_cast<T>((2.0 * key.uniform(i, j, 0) - 1.0) * a);
      return;
    }
    case InitKind::kXavierNormal: {
      double sd =
          init.gain * std::sqrt(2.0 / static_cast<double>(std::max<Eigen::Index>(r + c, 1)));
      for (Eigen::Index i = 0; i < r; ++i)
        for (Eigen::Index j = 0; j < c; ++j) w(i, j) = static_cast<T>(sd * normal(key, i, j));
      return;
    }
    case InitKind::kOrthogonal: {
      if (r == 0 || c == 0) return;
      const Eigen::Index big = std::max(r, c), small = std::min(r, c);
      std::vector<double> q(static_cast<size_t>(big) * small);  // row-major big x small
      for (Eigen::Index i = 0; i < big; ++i)
        for (Eigen::Index j = 0; j < small; ++j) q[i * small + j] = normal(key, i, j);
      orthonormalise(q, big, small);
      for (Eigen::Index i = 0; i < big; ++i)
        for (Eigen::Index j = 0; j < small; ++j) {
          const T v = static_cast<T>(init.gain * q[i * small + j]);
          if (r >= c)
            w(i, j) = v;
          else
            w(j, i) = v;
        }
      return;
    }
  }
}

template void init_tensor<float>(MatMap<float>, const Init&, rng::StreamKey);
template void init_tensor<double>(MatMap<double>, const Init&, rng::StreamKey);

}  // namespace mf::nn
