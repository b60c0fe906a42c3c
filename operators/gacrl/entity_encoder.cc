#include "operators/gacrl/entity_encoder.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mf::gacrl {

int EntityLayout::entities() const {
  int m = 0;
  for (const EntitySegment& s : segments) m += s.kept();
  return m;
}

std::string EntityLayout::check() const {
  if (types <= 0) return "types must be positive";
  if (segments.empty()) return "no entity segments";
  for (const EntitySegment& s : segments) {
    if (s.count <= 0 || s.offset < 0 || s.offset + 2 * s.count > obs_width)
      return "an entity segment (offset " + std::to_string(s.offset) + ", " +
             std::to_string(s.count) + " entities of 2) does not fit an observation of " +
             std::to_string(obs_width);
    if (s.nearest < 0 || (s.kept() < s.count && s.count > EntitySegment::kMaxNearestOf))
      return "an entity segment keeps its nearest " + std::to_string(s.nearest) + " of " +
             std::to_string(s.count) + " entities; expected 0 (all) or a positive number, and " +
             "at most " + std::to_string(EntitySegment::kMaxNearestOf) + " to choose from";
    if (s.type < 0 || s.type >= types)
      return "entity type " + std::to_string(s.type) +
             " is not below types = " + std::to_string(types);
  }
  return "";
}

template <class T>
void build_entities(const float* obs, int rows, const EntityLayout& layout, T* out) {
  const int C = layout.channels();
  for (int r = 0; r < rows; ++r) {
    const float* o = obs + static_cast<int64_t>(r) * layout.obs_width;
    for (const EntitySegment& s : layout.segments) {
      const bool all = s.kept() == s.count;
      // Squared offset norms; entity k is kept when fewer than `nearest` entities are nearer
      // (a tie goes to the lower index), so exactly kept() survive, in segment order. A NaN
      // offset counts as infinitely far: the order stays total and the count exact.
      float d2[EntitySegment::kMaxNearestOf];
      if (!all)
        for (int k = 0; k < s.count; ++k) {
          const float x = o[s.offset + 2 * k], y = o[s.offset + 2 * k + 1];
          const float d = x * x + y * y;
          d2[k] = std::isnan(d) ? std::numeric_limits<float>::infinity() : d;
        }
      for (int k = 0; k < s.count; ++k) {
        if (!all) {
          int nearer = 0;
          for (int j = 0; j < s.count; ++j) nearer += d2[j] < d2[k] || (d2[j] == d2[k] && j < k);
          if (nearer >= s.nearest) continue;
        }
        out[0] = static_cast<T>(o[s.offset + 2 * k]);
        out[1] = static_cast<T>(o[s.offset + 2 * k + 1]);
        std::fill(out + 2, out + C, T(0));
        out[2 + s.type] = T(1);
        out += C;
      }
    }
  }
}

template void build_entities<float>(const float*, int, const EntityLayout&, float*);
template void build_entities<double>(const float*, int, const EntityLayout&, double*);

void entity_rows(int rows, int entities, std::vector<int32_t>& out) {
  out.resize(static_cast<size_t>(rows) * entities);
  for (int r = 0; r < rows; ++r)
    std::fill(out.begin() + static_cast<int64_t>(r) * entities,
              out.begin() + static_cast<int64_t>(r + 1) * entities, r);
}

namespace {
nn::MlpConfig decoder_config(const EncoderConfig& c) {
  nn::MlpConfig d;
  d.in = c.latent + c.types;
  d.hidden = {c.decoder_hidden};
  d.out = 2;
  return d;
}
}  // namespace

template <class T>
void EntityEncoder<T>::count(nn::ParamCount<T>& n, const EncoderConfig& c) {
  int64_t in = 2 + c.types;
  for (int l = 0; l < c.layers; ++l) {
    nn::Linear<T>::count(n, in, c.hidden);
    in = c.hidden;
  }
  for (int h = 0; h < c.pool_heads; ++h) nn::Linear<T>::count(n, c.hidden, 1);
  const int64_t pooled = static_cast<int64_t>(1 + c.pool_heads) * c.hidden;
  nn::Linear<T>::count(n, pooled, c.latent);
  if (!c.vae) return;
  nn::Linear<T>::count(n, pooled, c.latent);
  nn::Mlp<T>::count(n, decoder_config(c));
}

template <class T>
EntityEncoder<T>::EntityEncoder(nn::ParamStore<T>& store, const std::string& name,
                                const EncoderConfig& c, rng::StreamKey key)
    : c_(c) {
  const nn::Init relu{nn::InitKind::kOrthogonal, nn::gain_for(nn::Act::kRelu)};
  int in = 2 + c.types;
  for (int l = 0; l < c.layers; ++l) {
    per_entity_.emplace_back(store, name + ".conv" + std::to_string(l), in, c.hidden, relu, key);
    in = c.hidden;
  }
  // Small scores at first: every head starts close to the mean.
  for (int h = 0; h < c.pool_heads; ++h) {
    pool_score_.emplace_back(store, name + ".pool" + std::to_string(h), c.hidden, 1,
                             nn::Init{nn::InitKind::kOrthogonal, 0.01}, key);
  }
  const int pooled = (1 + c.pool_heads) * c.hidden;
  mu_ = nn::Linear<T>(store, name + ".mu", pooled, c.latent, nn::Init{}, key);
  if (!c.vae) return;
  logvar_ = nn::Linear<T>(store, name + ".logvar", pooled, c.latent,
                          nn::Init{nn::InitKind::kOrthogonal, 0.01}, key);
  decoder_ = nn::Mlp<T>(store, name + ".decoder", decoder_config(c), key);
}

template <class T>
typename EntityEncoder<T>::Encoded EntityEncoder<T>::encode(nn::Tape<T>& tape, nn::Var entities,
                                                            std::span<const int32_t> entity_row,
                                                            int rows) const {
  nn::Var h = entities;
  for (const nn::Linear<T>& l : per_entity_) h = l.forward(tape, h, nn::Act::kRelu);
  nn::Var pooled = tape.segment_mean(h, entity_row, rows);  // mean over each agent's M
  if (!pool_score_.empty()) {
    std::vector<nn::Var> parts{pooled};
    for (const nn::Linear<T>& score : pool_score_) {
      const nn::Var w = tape.segment_softmax(score.forward(tape, h), entity_row, rows);
      parts.push_back(tape.segment_sum(tape.mul_col(h, w), entity_row, rows));
    }
    pooled = tape.concat_cols(parts);
  }
  return Encoded{mu_.forward(tape, pooled), c_.vae ? logvar_.forward(tape, pooled) : nn::Var{}};
}

template <class T>
void EntityEncoder<T>::infer_mu(const T* entities, int rows, int entities_per_row,
                                nn::Workspace<T>& ws, size_t slot, T* mu) const {
  MF_NN_CHECK(c_.pool_heads == 0, "EntityEncoder::infer_mu: mean pooling only");
  const int M = entities_per_row;
  const int64_t ent = static_cast<int64_t>(rows) * M;
  const T* x = entities;
  int width = 2 + c_.types;
  for (size_t l = 0; l < per_entity_.size(); ++l) {  // ping-pong between two slots
    T* y = ws.get(slot + l % 2, static_cast<size_t>(ent) * c_.hidden);
    per_entity_[l].infer(nn::CMatMap<T>(x, ent, width), nn::MatMap<T>(y, ent, c_.hidden),
                         nn::Act::kRelu);
    x = y;
    width = c_.hidden;
  }
  // The tape's segment_mean: each agent's entity rows added in order onto zero, then scaled by
  // the inverse count, so the bits are encode()'s.
  T* pooled = ws.get(slot + 2, static_cast<size_t>(rows) * width);
  std::fill(pooled, pooled + static_cast<size_t>(rows) * width, T(0));
  const T inv = T(1) / static_cast<T>(M);
  for (int r = 0; r < rows; ++r) {
    T* p = pooled + static_cast<size_t>(r) * width;
    for (int m = 0; m < M; ++m) {
      const T* h = x + (static_cast<size_t>(r) * M + m) * width;
      for (int c = 0; c < width; ++c) p[c] += h[c];
    }
    for (int c = 0; c < width; ++c) p[c] *= inv;
  }
  mu_.infer(nn::CMatMap<T>(pooled, rows, width), nn::MatMap<T>(mu, rows, c_.latent));
}

template <class T>
nn::Var EntityEncoder<T>::vae_loss(nn::Tape<T>& tape, const Encoded& e, nn::Var entities,
                                   std::span<const int32_t> entity_row, T beta, rng::StreamKey key,
                                   uint64_t row_offset) const {
  const nn::Var z = tape.gaussian_sample(e.mu, e.logvar, key, 0, row_offset);
  const nn::Var dec_in =
      tape.concat_cols({tape.gather_rows(z, entity_row), tape.slice_cols(entities, 2, c_.types)});
  const nn::Var recon =
      tape.mse_loss(decoder_.forward(tape, dec_in), tape.slice_cols(entities, 0, 2));
  return tape.add(recon, tape.scale(tape.mean(tape.gaussian_kl_std(e.mu, e.logvar)), beta));
}

template class EntityEncoder<float>;
template class EntityEncoder<double>;

}  // namespace mf::gacrl
