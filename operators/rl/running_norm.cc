#include "operators/rl/running_norm.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace mf::rl {

RunningNorm::RunningNorm(int dim, RunningNormOptions options)
    : dim_(dim),
      options_(options),
      mean_(dim, 0.0),
      m2_(dim, 0.0),
      batch_mean_(dim, 0.0),
      batch_m2_(dim, 0.0),
      shift_(dim, 0.0f),
      scale_(dim, 1.0f),
      inv_scale_(dim, 1.0f) {
  refresh_cache();
}

void RunningNorm::reset() {
  count_ = 0.0;
  std::fill(mean_.begin(), mean_.end(), 0.0);
  std::fill(m2_.begin(), m2_.end(), 0.0);
  refresh_cache();
}

void RunningNorm::update(const float* x, int64_t rows) {
  if (rows <= 0) return;
  const size_t D = static_cast<size_t>(dim_);
  // Two-pass batch moments in double.
  std::fill(batch_mean_.begin(), batch_mean_.end(), 0.0);
  std::fill(batch_m2_.begin(), batch_m2_.end(), 0.0);
  for (int64_t r = 0; r < rows; ++r) {
    const float* row = x + static_cast<size_t>(r) * D;
    for (size_t d = 0; d < D; ++d) batch_mean_[d] += row[d];
  }
  const double n = static_cast<double>(rows);
  for (size_t d = 0; d < D; ++d) batch_mean_[d] /= n;
  for (int64_t r = 0; r < rows; ++r) {
    const float* row = x + static_cast<size_t>(r) * D;
    for (size_t d = 0; d < D; ++d) {
      const double dev = row[d] - batch_mean_[d];
      batch_m2_[d] += dev * dev;
    }
  }
  // Decay the past, then a Chan merge of (beta*W, mean, beta*M2) with (n, batch_mean, batch_M2).
  const double wa = options_.beta * count_;
  const double w = wa + n;
  for (size_t d = 0; d < D; ++d) {
    const double delta = batch_mean_[d] - mean_[d];
    mean_[d] += delta * (n / w);
    m2_[d] = options_.beta * m2_[d] + batch_m2_[d] + delta * delta * (wa * n / w);
  }
  count_ = w;
  refresh_cache();
}

void RunningNorm::merge(const RunningNorm& other) {
  if (other.count_ <= 0.0) return;
  const double wa = count_;
  const double wb = other.count_;
  const double w = wa + wb;
  for (int d = 0; d < dim_; ++d) {
    const double delta = other.mean_[d] - mean_[d];
    mean_[d] += delta * (wb / w);
    m2_[d] += other.m2_[d] + delta * delta * (wa * wb / w);
  }
  count_ = w;
  refresh_cache();
}

double RunningNorm::variance(int d) const {
  if (count_ <= 0.0) return 1.0;
  return std::max(m2_[d] / count_, options_.var_floor);
}

double RunningNorm::stddev(int d) const {
  return std::sqrt(variance(d) + options_.epsilon);
}

void RunningNorm::refresh_cache() {
  for (int d = 0; d < dim_; ++d) {
    const double s = stddev(d);
    shift_[d] = static_cast<float>(mean_[d]);
    scale_[d] = static_cast<float>(s);
    inv_scale_[d] = static_cast<float>(1.0 / s);
  }
}

void RunningNorm::normalize(const float* in, float* out, int64_t rows) const {
  const size_t D = static_cast<size_t>(dim_);
  const float* sh = shift_.data();
  const float* is = inv_scale_.data();
  const float c = options_.clip;
  for (int64_t r = 0; r < rows; ++r) {
    const float* a = in + static_cast<size_t>(r) * D;
    float* b = out + static_cast<size_t>(r) * D;
    if (c > 0.0f) {
      for (size_t d = 0; d < D; ++d) b[d] = std::clamp((a[d] - sh[d]) * is[d], -c, c);
    } else {
      for (size_t d = 0; d < D; ++d) b[d] = (a[d] - sh[d]) * is[d];
    }
  }
}

void RunningNorm::denormalize(const float* in, float* out, int64_t rows) const {
  const size_t D = static_cast<size_t>(dim_);
  const float* sh = shift_.data();
  const float* sc = scale_.data();
  for (int64_t r = 0; r < rows; ++r) {
    const float* a = in + static_cast<size_t>(r) * D;
    float* b = out + static_cast<size_t>(r) * D;
    for (size_t d = 0; d < D; ++d) b[d] = a[d] * sc[d] + sh[d];
  }
}

NamedVectors RunningNorm::save_state(const std::string& prefix) const {
  NamedVectors s;
  s[prefix + "count"] = {count_};
  s[prefix + "mean"] = mean_;
  s[prefix + "m2"] = m2_;
  return s;
}

bool RunningNorm::load_state(const NamedVectors& state, const std::string& prefix,
                             std::string* error) {
  auto fail = [&](const std::string& msg) {
    if (error != nullptr) *error = "RunningNorm::load_state: " + msg;
    return false;
  };
  const auto c = state.find(prefix + "count");
  const auto m = state.find(prefix + "mean");
  const auto q = state.find(prefix + "m2");
  if (c == state.end()) return fail("missing '" + prefix + "count'");
  if (m == state.end()) return fail("missing '" + prefix + "mean'");
  if (q == state.end()) return fail("missing '" + prefix + "m2'");
  if (c->second.size() != 1) return fail("'" + prefix + "count' must have 1 element");
  const size_t D = static_cast<size_t>(dim_);
  if (m->second.size() != D || q->second.size() != D) {
    return fail("'" + prefix + "mean'/'" + prefix + "m2' must have " + std::to_string(D) +
                " elements, got " + std::to_string(m->second.size()) + "/" +
                std::to_string(q->second.size()));
  }
  if (!(c->second[0] >= 0.0)) return fail("negative or NaN count");
  count_ = c->second[0];
  mean_ = m->second;  // same size: assignment reuses the storage
  m2_ = q->second;
  refresh_cache();
  return true;
}

}  // namespace mf::rl
