#include <cstring>

#include "plugins/ppo_common/ppo_plugin.h"

namespace mf::ppo_plugin {

void to_graph_state(const nn::StateDict& in, StateDict& out) {
  for (const auto& [name, t] : in.tensors) {
    Tensor g(DType::kF32, Shape::from(t.shape));
    if (!t.data.empty()) std::memcpy(g.f32(), t.data.data(), t.data.size() * sizeof(float));
    out.tensors[name] = std::move(g);
  }
  for (const auto& [name, v] : in.scalars) out.scalars[name] = v;
  for (const auto& [name, v] : in.integers) out.ints[name] = v;
}

Status from_graph_state(const StateDict& in, nn::StateDict& out) {
  for (const auto& [name, t] : in.tensors) {
    if (t.dtype() != DType::kF32) return Status::error("state tensor '" + name + "' is not f32");
    nn::Tensor n;
    n.shape = t.shape().to_vector();
    n.data.assign(t.f32(), t.f32() + t.numel());
    out.tensors[name] = std::move(n);
  }
  for (const auto& [name, v] : in.scalars) out.scalars[name] = v;
  for (const auto& [name, v] : in.ints) out.integers[name] = v;
  return Status();
}

}  // namespace mf::ppo_plugin
