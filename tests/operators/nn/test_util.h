// Helpers for the nn tests: counter-stream random matrices and a finite-difference checker.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "base/counter_rng.h"
#include "operators/nn/tape.h"

namespace mf::nn::testing {

template <class T>
Mat<T> random_mat(int rows, int cols, uint64_t seed, double lo = -1.0, double hi = 1.0) {
  auto key = rng::StreamKey::make(seed, rng::stream_id("nn.test"), 0, 0);
  Mat<T> m(rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j)
      m(i, j) = static_cast<T>(
          lo + (hi - lo) * key.uniform(static_cast<uint64_t>(i), static_cast<uint64_t>(j), 0));
  return m;
}

inline int random_int(uint64_t seed, uint64_t i, int lo, int hi) {  // [lo, hi]
  auto key = rng::StreamKey::make(seed, rng::stream_id("nn.test.int"), 0, 0);
  return lo + static_cast<int>(key.below(static_cast<uint32_t>(hi - lo + 1), i, 0, 0));
}

// Loss = sum(weights .* op(inputs)); checks d loss / d input against central differences in
// double, then checks that float values and gradients agree with the double ones.
// build(tape, vars) -> Var is a generic lambda called with Tape<double> and Tape<float>.
template <class Build>
void grad_check(const std::string& what, std::vector<Mat<double>> inputs, Build build,
                uint64_t seed = 7, double tol = 1e-6) {
  SCOPED_TRACE(what);
  auto run = [&](auto& tape, const auto& xs, std::vector<Var>& vars, Var& out) {
    using T = typename std::decay_t<decltype(xs[0])>::Scalar;
    tape.reset();
    vars.clear();
    for (const auto& x : xs) vars.push_back(tape.leaf(x));
    out = build(tape, vars);
    Mat<T> w = random_mat<double>(tape.rows(out), tape.cols(out), seed + 99).template cast<T>();
    return tape.sum(tape.mul(out, tape.input(w)));
  };
  Tape<double> t;
  std::vector<Var> vars;
  Var out;
  Var loss = run(t, inputs, vars, out);
  t.backward(loss);
  std::vector<Mat<double>> grads;
  for (Var v : vars) grads.push_back(t.grad(v));
  Mat<double> outv = t.value(out);
  const double h = 1e-6;
  for (size_t k = 0; k < inputs.size(); ++k) {
    for (Eigen::Index i = 0; i < inputs[k].size(); ++i) {
      auto xs = inputs;
      xs[k].data()[i] += h;
      double fp = t.scalar(run(t, xs, vars, out));
      xs[k].data()[i] -= 2 * h;
      double fm = t.scalar(run(t, xs, vars, out));
      double fd = (fp - fm) / (2 * h);
      double an = grads[k].data()[i];
      ASSERT_NEAR(an, fd, tol * (1.0 + std::abs(fd)))
          << "input " << k << " element " << i << " shape " << inputs[k].rows() << "x"
          << inputs[k].cols();
    }
  }
  // Float agrees with double.
  std::vector<Mat<float>> xf;
  for (const auto& x : inputs) xf.push_back(x.cast<float>());
  Tape<float> tf;
  std::vector<Var> vf;
  Var of;
  Var lf = run(tf, xf, vf, of);
  tf.backward(lf);
  Mat<float> ov = tf.value(of);
  ASSERT_EQ(ov.rows(), outv.rows());
  ASSERT_EQ(ov.cols(), outv.cols());
  for (Eigen::Index i = 0; i < ov.size(); ++i) {
    double ref = outv.data()[i];
    if (std::isinf(ref)) {
      EXPECT_EQ(static_cast<double>(ov.data()[i]), ref);
      continue;
    }
    EXPECT_NEAR(ov.data()[i], ref, 1e-4 * (1.0 + std::abs(ref))) << "float value " << i;
  }
  for (size_t k = 0; k < inputs.size(); ++k) {
    Mat<float> g = tf.grad(vf[k]);
    for (Eigen::Index i = 0; i < g.size(); ++i)
      EXPECT_NEAR(g.data()[i], grads[k].data()[i], 2e-3 * (1.0 + std::abs(grads[k].data()[i])))
          << "float grad input " << k << " element " << i;
  }
}

}  // namespace mf::nn::testing
