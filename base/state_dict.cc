#include "base/state_dict.h"

#include <algorithm>
#include <cstring>
#include <utility>

namespace mf {

void StateDict::merge_prefixed(const std::string& prefix, const StateDict& other) {
  const std::string p = prefix.empty() ? "" : prefix + ".";
  for (const auto& [k, v] : other.tensors) tensors[p + k] = v;
  for (const auto& [k, v] : other.scalars) scalars[p + k] = v;
  for (const auto& [k, v] : other.ints) ints[p + k] = v;
  for (const auto& [k, v] : other.strings) strings[p + k] = v;
}

void StateDict::merge_prefixed(const std::string& prefix, StateDict&& other) {
  const std::string p = prefix.empty() ? "" : prefix + ".";
  for (auto& [k, v] : other.tensors) tensors[p + k] = std::move(v);
  for (const auto& [k, v] : other.scalars) scalars[p + k] = v;
  for (const auto& [k, v] : other.ints) ints[p + k] = v;
  for (auto& [k, v] : other.strings) strings[p + k] = std::move(v);
  other = StateDict();
}

StateDict StateDict::sub(const std::string& prefix) const {
  StateDict out;
  const std::string p = prefix + ".";
  auto take = [&](const auto& from, auto& to) {
    for (const auto& [k, v] : from)
      if (k.compare(0, p.size(), p) == 0) to[k.substr(p.size())] = v;
  };
  take(tensors, out.tensors);
  take(scalars, out.scalars);
  take(ints, out.ints);
  take(strings, out.strings);
  return out;
}

template <class T>
void StateDict::put_matrix(const std::string& name, int64_t rows, int64_t cols, const T* data) {
  Tensor t(DType::kF32, Shape{rows, cols});
  float* out = t.f32();
  for (int64_t i = 0; i < rows * cols; ++i) out[i] = static_cast<float>(data[i]);
  tensors[name] = std::move(t);
}

template <class T>
Status StateDict::get_matrix(const std::string& name, int64_t rows, int64_t cols, T* out) const {
  auto it = tensors.find(name);
  if (it == tensors.end()) return Status::error("missing tensor '" + name + "'");
  const Tensor& t = it->second;
  if (t.dtype() != DType::kF32) return Status::error("tensor '" + name + "' is i32, expected f32");
  const Shape want{rows, cols};
  if (t.shape() != want)
    return Status::error("tensor '" + name + "' has shape " + t.shape().to_string() +
                         ", expected " + want.to_string());
  const float* in = t.f32();
  for (int64_t i = 0; i < t.numel(); ++i) out[i] = static_cast<T>(in[i]);
  return Status();
}

Status StateDict::get_scalar(const std::string& name, double& out) const {
  auto it = scalars.find(name);
  if (it == scalars.end()) return Status::error("missing scalar '" + name + "'");
  out = it->second;
  return Status();
}

Status StateDict::get_int(const std::string& name, int64_t& out) const {
  auto it = ints.find(name);
  if (it == ints.end()) return Status::error("missing integer '" + name + "'");
  out = it->second;
  return Status();
}

Status StateDict::check_no_extra_tensors(const std::string& prefix,
                                         const std::vector<std::string>& names) const {
  for (auto it = tensors.lower_bound(prefix); it != tensors.end(); ++it) {
    if (it->first.compare(0, prefix.size(), prefix) != 0) break;
    if (std::find(names.begin(), names.end(), it->first) == names.end())
      return Status::error("unexpected extra tensor '" + it->first + "'");
  }
  return Status();
}

template void StateDict::put_matrix<float>(const std::string&, int64_t, int64_t, const float*);
template void StateDict::put_matrix<double>(const std::string&, int64_t, int64_t, const double*);
template Status StateDict::get_matrix<float>(const std::string&, int64_t, int64_t, float*) const;
template Status StateDict::get_matrix<double>(const std::string&, int64_t, int64_t, double*) const;

nlohmann::json StateDict::to_json() const {
  nlohmann::json j = nlohmann::json::object();
  nlohmann::json jt = nlohmann::json::object();
  for (const auto& [k, t] : tensors) {
    nlohmann::json e;
    e["dtype"] = t.dtype() == DType::kF32 ? "f32" : "i32";
    e["shape"] = t.shape().to_vector();
    nlohmann::json data = nlohmann::json::array();
    if (t.dtype() == DType::kF32) {
      // Bit patterns keep every float exactly (NaN payloads and signed zeros included).
      for (int64_t i = 0; i < t.numel(); ++i) {
        uint32_t bits;
        std::memcpy(&bits, t.f32() + i, 4);
        data.push_back(bits);
      }
    } else {
      for (int64_t i = 0; i < t.numel(); ++i) data.push_back(t.i32()[i]);
    }
    e["data"] = std::move(data);
    jt[k] = std::move(e);
  }
  j["tensors"] = std::move(jt);
  j["scalars"] = scalars;
  j["ints"] = ints;
  j["strings"] = strings;
  return j;
}

Result<StateDict> StateDict::from_json(const nlohmann::json& j) {
  StateDict d;
  try {
    if (j.contains("tensors")) {
      for (const auto& [k, e] : j.at("tensors").items()) {
        const std::string dt = e.at("dtype").get<std::string>();
        const auto dims = e.at("shape").get<std::vector<int64_t>>();
        if (dims.size() > static_cast<size_t>(Shape::kMaxRank))
          return Status::error("state tensor '" + k + "': rank " + std::to_string(dims.size()) +
                               " is above the maximum " + std::to_string(Shape::kMaxRank));
        const Shape shape = Shape::from(dims);
        const auto& data = e.at("data");
        // Checked before allocating: a crafted shape ([2^40, 1] with a few values) must not
        // reach the allocator, nor wrap around to a small count.
        const std::optional<int64_t> numel = shape.checked_numel();
        if (!numel || !data.is_array() || static_cast<int64_t>(data.size()) != *numel)
          return Status::error("state tensor '" + k + "': data size " +
                               (data.is_array() ? std::to_string(data.size()) : "(not an array)") +
                               " does not match shape " + shape.to_string());
        Tensor t(dt == "f32" ? DType::kF32 : DType::kI32, shape);
        for (int64_t i = 0; i < t.numel(); ++i) {
          if (t.dtype() == DType::kF32) {
            uint32_t bits = data[static_cast<size_t>(i)].get<uint32_t>();
            std::memcpy(t.f32() + i, &bits, 4);
          } else {
            t.i32()[i] = data[static_cast<size_t>(i)].get<int32_t>();
          }
        }
        d.tensors[k] = std::move(t);
      }
    }
    if (j.contains("scalars")) d.scalars = j.at("scalars").get<std::map<std::string, double>>();
    if (j.contains("ints")) d.ints = j.at("ints").get<std::map<std::string, int64_t>>();
    if (j.contains("strings"))
      d.strings = j.at("strings").get<std::map<std::string, std::string>>();
  } catch (const std::exception& e) {
    return Status::error(std::string("malformed state dict: ") + e.what());
  }
  return d;
}

}  // namespace mf
