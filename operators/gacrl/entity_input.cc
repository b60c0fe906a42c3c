#include "operators/gacrl/entity_input.h"

#include <algorithm>

namespace mf::gacrl {

std::string EntityTrunk::check() const {
  if (std::string e = layout.check(); !e.empty()) return "entity layout: " + e;
  if (encoder.hidden < 1 || encoder.layers < 1 || encoder.latent < 1)
    return "entity encoder: hidden, layers and latent must be >= 1";
  if (encoder.pool_heads != 0 || encoder.vae || encoder.types != layout.types)
    return "entity encoder: mean pooling, no VAE head, the layout's types";
  return "";
}

EntityInput::EntityInput(nn::ParamStore<float>& store, const std::string& name,
                         const EntityTrunk& trunk, int row_width, int extra_offset, int extra,
                         rng::StreamKey key)
    : trunk_(trunk),
      entities_(trunk.layout.entities()),
      extra_offset_(extra_offset),
      extra_(extra),
      encoder_(store, name, trunk.encoder, key) {
  // Entities are read from input rows, whose stride is the input's width.
  trunk_.layout.obs_width = row_width;
}

void EntityInput::count(nn::ParamCount<float>& n, const EntityTrunk& trunk) {
  EntityEncoder<float>::count(n, trunk.encoder);
}

void EntityInput::reserve(int64_t rows) {
  if (static_cast<int64_t>(entity_row_.size()) < rows * entities_)
    entity_rows(static_cast<int>(rows), entities_, entity_row_);
}

size_t EntityInput::scratch_floats(int64_t rows) const {
  return static_cast<size_t>(rows) * entities_ * trunk_.layout.channels();
}

nn::Var EntityInput::forward(nn::Tape<float>& t, const float* input, int rows,
                             float* scratch) const {
  const int64_t ent_rows = static_cast<int64_t>(rows) * entities_;
  MF_NN_CHECK(static_cast<int64_t>(entity_row_.size()) >= ent_rows,
              "EntityInput: reserve() the rows before forward");
  build_entities(input, rows, trunk_.layout, scratch);
  const nn::Var ent = t.view(scratch, static_cast<int>(ent_rows), trunk_.layout.channels());
  const std::span<const int32_t> seg(entity_row_.data(), static_cast<size_t>(ent_rows));
  const nn::Var mu = encoder_.encode(t, ent, seg, rows).mu;
  if (extra_ == 0) return mu;
  const nn::Var row = t.view(input, rows, trunk_.layout.obs_width);
  return t.concat_cols({mu, t.slice_cols(row, extra_offset_, extra_)});
}

const float* EntityInput::infer(const float* input, int rows, nn::Workspace<float>& ws,
                                size_t slot) const {
  const int latent = trunk_.encoder.latent, width = out_dim();
  float* ent = ws.get(slot, scratch_floats(rows));
  build_entities(input, rows, trunk_.layout, ent);
  float* mu = ws.get(slot + 4, static_cast<size_t>(rows) * latent);
  encoder_.infer_mu(ent, rows, entities_, ws, slot + 1, mu);
  if (extra_ == 0) return mu;
  float* out = ws.get(slot + 5, static_cast<size_t>(rows) * width);
  const int stride = trunk_.layout.obs_width;
  for (int r = 0; r < rows; ++r) {
    std::copy_n(mu + static_cast<size_t>(r) * latent, latent, out + static_cast<size_t>(r) * width);
    std::copy_n(input + static_cast<size_t>(r) * stride + extra_offset_, extra_,
                out + static_cast<size_t>(r) * width + latent);
  }
  return out;
}

}  // namespace mf::gacrl
