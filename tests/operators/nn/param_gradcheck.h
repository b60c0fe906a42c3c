// For tests of modules built on the nn library: the gradients a loss accumulates into a
// ParamStore<double> against central differences of the same loss.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <initializer_list>
#include <string>
#include <vector>

#include "operators/nn/params.h"

namespace mf::test {

// loss(backward) evaluates the loss and, when backward is true, accumulates its gradients into
// the store. Checks every `stride`-th element of every parameter whose name contains none of
// `skip` (e.g. heads off the path being checked); returns how many elements were checked.
template <class Loss>
int expect_param_gradients_match(nn::ParamStore<double>& store, Loss&& loss, int stride,
                                 std::initializer_list<const char*> skip = {}) {
  store.zero_grad();
  loss(true);
  const std::vector<double> analytic(store.grads(), store.grads() + store.size());
  double* p = store.values();
  int checked = 0;
  for (const auto& e : store.entries()) {
    bool skipped = false;
    for (const char* s : skip) skipped = skipped || e.name.find(s) != std::string::npos;
    if (skipped) continue;
    for (int k = 0; k < e.rows * e.cols; k += stride) {
      const size_t i = e.offset + static_cast<size_t>(k);
      const double keep = p[i], h = 1e-6;
      p[i] = keep + h;
      const double up = loss(false);
      p[i] = keep - h;
      const double down = loss(false);
      p[i] = keep;
      const double numeric = (up - down) / (2 * h);
      EXPECT_NEAR(analytic[i], numeric, 1e-5 * (1.0 + std::abs(numeric)))
          << e.name << "[" << k << "]";
      ++checked;
    }
  }
  return checked;
}

}  // namespace mf::test
