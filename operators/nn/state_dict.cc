#include "operators/nn/state_dict.h"

#include <algorithm>

namespace mf::nn {

namespace {
std::string shape_str(const std::vector<int64_t>& s) {
  std::string r = "[";
  for (size_t i = 0; i < s.size(); ++i) r += (i ? ", " : "") + std::to_string(s[i]);
  return r + "]";
}
}  // namespace

template <class T>
void StateDict::put(std::string name, int64_t rows, int64_t cols, const T* data) {
  Tensor t;
  t.shape = {rows, cols};
  t.data.resize(static_cast<size_t>(rows * cols));
  for (size_t i = 0; i < t.data.size(); ++i) t.data[i] = static_cast<float>(data[i]);
  tensors[std::move(name)] = std::move(t);
}

template <class T>
Status StateDict::get(std::string_view name, int64_t rows, int64_t cols, T* out) const {
  auto it = tensors.find(name);
  if (it == tensors.end())
    return Status::error(source + ": missing tensor '" + std::string(name) + "'");
  const Tensor& t = it->second;
  std::vector<int64_t> want = {rows, cols};
  if (t.shape != want)
    return Status::error(source + ": tensor '" + std::string(name) + "' has shape " +
                         shape_str(t.shape) + ", expected " + shape_str(want));
  for (size_t i = 0; i < t.data.size(); ++i) out[i] = static_cast<T>(t.data[i]);
  return Status();
}

Status StateDict::get_scalar(std::string_view name, double& out) const {
  auto it = scalars.find(name);
  if (it == scalars.end())
    return Status::error(source + ": missing scalar '" + std::string(name) + "'");
  out = it->second;
  return Status();
}

Status StateDict::get_integer(std::string_view name, int64_t& out) const {
  auto it = integers.find(name);
  if (it == integers.end())
    return Status::error(source + ": missing integer '" + std::string(name) + "'");
  out = it->second;
  return Status();
}

Status StateDict::check_no_extra(const std::vector<std::string>& prefixes) const {
  auto claimed = [&](const std::string& n) {
    return std::any_of(prefixes.begin(), prefixes.end(),
                       [&](const std::string& p) { return n.rfind(p, 0) == 0; });
  };
  for (const auto& [n, t] : tensors)
    if (!claimed(n)) return Status::error(source + ": unexpected extra tensor '" + n + "'");
  for (const auto& [n, v] : scalars)
    if (!claimed(n)) return Status::error(source + ": unexpected extra scalar '" + n + "'");
  for (const auto& [n, v] : integers)
    if (!claimed(n)) return Status::error(source + ": unexpected extra integer '" + n + "'");
  return Status();
}

Status StateDict::check_no_extra_under(std::string_view prefix,
                                       const std::vector<std::string>& names) const {
  for (auto it = tensors.lower_bound(prefix); it != tensors.end(); ++it) {
    if (it->first.compare(0, prefix.size(), prefix) != 0) break;
    if (std::find(names.begin(), names.end(), it->first) == names.end())
      return Status::error(source + ": unexpected extra tensor '" + it->first + "'");
  }
  return Status();
}

template void StateDict::put<float>(std::string, int64_t, int64_t, const float*);
template void StateDict::put<double>(std::string, int64_t, int64_t, const double*);
template Status StateDict::get<float>(std::string_view, int64_t, int64_t, float*) const;
template Status StateDict::get<double>(std::string_view, int64_t, int64_t, double*) const;

}  // namespace mf::nn
