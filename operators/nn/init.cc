#include "operators/nn/init.h"

#include <Eigen/QR>
#include <cmath>

namespace mf::nn {

namespace {
double normal(rng::StreamKey key, uint64_t i, uint64_t j) {
  double u1 = key.uniform(i, j, 0), u2 = key.uniform(i, j, 1);
  return std::sqrt(-2.0 * std::log(1.0 - u1)) * std::cos(6.283185307179586476925 * u2);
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
      Eigen::MatrixXd a(big, small);
      for (Eigen::Index i = 0; i < big; ++i)
        for (Eigen::Index j = 0; j < small; ++j) a(i, j) = normal(key, i, j);
      Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
      Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(big, small);
      Eigen::MatrixXd rr = qr.matrixQR().topRows(small).triangularView<Eigen::Upper>();
      for (Eigen::Index j = 0; j < small; ++j)
        if (rr(j, j) < 0) q.col(j) *= -1.0;
      q *= init.gain;
      if (r >= c)
        w = q.cast<T>();
      else
        w = q.transpose().cast<T>();
      return;
    }
  }
}

template void init_tensor<float>(MatMap<float>, const Init&, rng::StreamKey);
template void init_tensor<double>(MatMap<double>, const Init&, rng::StreamKey);

}  // namespace mf::nn
