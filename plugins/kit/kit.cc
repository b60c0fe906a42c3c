#include "plugins/kit/kit.h"

#include <cstdio>
#include <optional>
#include <stdexcept>
#include <utility>

namespace mf::kit {

namespace {

ParamSpec pspec(std::string name, ParamKind kind, nlohmann::json def, std::optional<double> lo,
                std::optional<double> hi, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.kind = kind;
  p.default_value = std::move(def);
  p.min = lo;
  p.max = hi;
  p.doc = std::move(doc);
  return p;
}

}  // namespace

ParamSpec env_param() {
  return pspec("env", ParamKind::kString, "env", {}, {},
               "name of the env resource (providing mf.env_shape) whose shape sets N and the "
               "widths");
}

ResourceDependency env_dependency() {
  return ResourceDependency{"env", std::string(EnvShape::kInterfaceId),
                            "the env whose shape (agents, widths, actions) sizes this resource"};
}

Result<EnvShape> env_shape(const ResourceContext& ctx) {
  auto shape = ctx.dependency<EnvShape>("env");
  if (!shape.ok()) return shape.status();
  return *shape.value();
}

Status require_discrete_actions(const ResourceContext& ctx, const EnvShape& shape) {
  if (shape.action.kind == ActionKind::kDiscrete) return Status();
  return Status::error(ctx.name + ": parameter env names '" + ctx.param_string("env") +
                       "', whose action space is continuous; this resource needs discrete actions");
}

Result<gacrl::EntityLayout> entity_layout(const std::string& who, const EnvShape& env,
                                          int64_t nearest_landmarks, int64_t nearest_agents) {
  gacrl::EntityLayout l;
  l.obs_width = env.obs_width;
  l.types = 4;
  for (const ObsSegment& s : env.obs_layout) {
    if (s.kind == ObsSegmentKind::kCommunication) continue;
    if (s.width != 2)
      return Status::error(who + ": the entity encoder reads 2-D entities, the env's '" +
                           std::string(obs_segment_kind_name(s.kind)) + "' entries are " +
                           std::to_string(s.width) + " wide");
    if (s.count == 0) continue;
    const int64_t nearest = s.kind == ObsSegmentKind::kLandmarkOffset     ? nearest_landmarks
                            : s.kind == ObsSegmentKind::kOtherAgentOffset ? nearest_agents
                                                                          : 0;
    l.segments.push_back({s.offset, s.count, static_cast<int>(s.kind), static_cast<int>(nearest)});
  }
  if (std::string e = l.check(); !e.empty()) return Status::error(who + ": " + e);
  return l;
}

Result<gacrl::EntityTrunk> entity_trunk(const ResourceContext& ctx, const EnvShape& env) {
  auto layout = entity_layout(ctx.name, env, 0, 0);
  if (!layout.ok()) return layout.status();
  gacrl::EntityTrunk t;
  t.layout = layout.value();
  t.encoder.types = t.layout.types;
  t.encoder.hidden = static_cast<int>(ctx.param_int(std::string(kEntityHidden.name)));
  t.encoder.layers = static_cast<int>(ctx.param_int(std::string(kEntityLayers.name)));
  t.encoder.latent = static_cast<int>(ctx.param_int(std::string(kEntityLatent.name)));
  t.encoder.vae = false;
  if (std::string e = t.check(); !e.empty()) return Status::error(ctx.name + ": " + e);
  return t;
}

Status bind_agents(const OpenContext& ctx, const EnvShape& env, const In& obs, int* E, int* N) {
  *E = static_cast<int>(ctx.symbol("E"));
  *N = static_cast<int>(ctx.symbol("N"));
  if (*N != env.agents)
    return Status::error(ctx.node_id() + ": inputs have N = " + std::to_string(*N) +
                         " agents, the env has " + std::to_string(env.agents));
  const std::vector<std::string>& dims = ctx.contract().inputs[obs.index].shape;
  const auto width = dims.empty() ? std::nullopt : eval_dim(dims.back(), ctx.symbols());
  if (!width || *width != env.obs_width)
    return Status::error(ctx.node_id() + ": port " + std::string(obs.name) + " declares width '" +
                         (dims.empty() ? "" : dims.back()) + "', the env observes " +
                         std::to_string(env.obs_width) + " floats per agent");
  return Status();
}

std::vector<ParamSpec> NetworkResource::network_params(const std::string& who) {
  return {
      env_param(),
      pspec("hidden", ParamKind::kInt, 64, 1, 4096, "hidden units per layer"),
      pspec("layers", ParamKind::kInt, 2, 1, 16, "hidden layers"),
      pspec("lr", ParamKind::kFloat, 7e-4, 0.0, 1.0, "Adam learning rate of the " + who),
      pspec("lr_final", ParamKind::kFloat, 0.0, 0.0, 1.0,
            "learning rate reached after lr_decay_episodes (linear decay, as MAPPO's "
            "use_linear_lr_decay)"),
      pspec("lr_decay_episodes", ParamKind::kInt, 0, 0, 1e15,
            "schedule episodes over which lr decays linearly to lr_final: the update of "
            "schedule episode e uses lr + (lr_final - lr) min(1, e / lr_decay_episodes); 0 = "
            "constant lr"),
      pspec("max_grad_norm", ParamKind::kFloat, 10.0, 0.0, 1e9, "gradient-norm clip (0 = off)"),
      pspec("seed_offset", ParamKind::kInt, 0, 0, 1e15, "added to the pipeline seed for the init"),
  };
}

ResourceContract NetworkResource::contract(std::string type_key, std::string doc,
                                           const std::string& who, std::vector<ParamSpec> extra,
                                           std::vector<std::string> extra_provides) {
  ResourceContract rc;
  rc.type_key = std::move(type_key);
  rc.doc = std::move(doc);
  rc.params = network_params(who);
  for (ParamSpec& p : extra) rc.params.push_back(std::move(p));
  rc.dependencies = {env_dependency()};
  rc.provides = {std::string(CounterSource::kInterfaceId)};
  for (std::string& id : extra_provides) rc.provides.push_back(std::move(id));
  return rc;
}

std::function<std::vector<MemoryPart>(const ResourceSizing&)> network_memory(NetworkBytes bytes) {
  return [bytes = std::move(bytes)](const ResourceSizing& sizing) -> std::vector<MemoryPart> {
    if (sizing.env == nullptr) return {};
    ResourceContext ctx;
    ctx.params = sizing.params;
    std::optional<Result<MemoryPart>> part;
    try {
      part.emplace(bytes(ctx, *sizing.env));
    } catch (const std::invalid_argument&) {
      // A parameter missing from the resolved set: validation already reported the resource's
      // parameters as invalid, and its memory is not estimated.
      return {};
    }
    if (!part->ok()) return {};
    part->value().what += ": parameters, gradients, optimiser state";
    return {std::move(part->value())};
  };
}

Status NetworkResource::open(const ResourceContext& ctx) {
  name_ = ctx.name;
  auto shape = env_shape(ctx);
  if (!shape.ok()) return shape.status();
  env_ = std::move(shape.value());
  const double lr = ctx.param_double("lr");
  const int64_t decay = ctx.param_int("lr_decay_episodes");
  lr_ = decay > 0 ? Schedule::linear(lr, ctx.param_double("lr_final"), static_cast<double>(decay))
                  : Schedule::constant(lr);
  init_seed_ = ctx.seed + static_cast<uint64_t>(ctx.param_int("seed_offset"));
  MF_RETURN_IF_ERROR(open_network(ctx));
  open_ = true;
  return Status();
}

Status NetworkResource::save_state(StateDict& out) const {
  if (!open_) return Status::error(name_ + ": save_state before open");
  save_network(out);
  if (!variant_key_.empty()) out.strings[variant_key_] = variant_;
  out.ints["gradient_steps"] = gradient_steps_;
  return Status();
}

Status NetworkResource::load_state(const StateDict& in) {
  if (!open_) return Status::error(name_ + ": load_state before open");
  // The run's optimiser-step count carries over even when the derived class rebuilds its
  // network (e.g. a critic of another kind after a swap).
  auto g = in.ints.find("gradient_steps");
  gradient_steps_ = g == in.ints.end() ? 0 : g->second;
  if (!variant_key_.empty()) {
    auto it = in.strings.find(variant_key_);
    if (it != in.strings.end() && it->second != variant_) {
      std::fprintf(stderr,
                   "[%s] %s rebuilt: the state holds an %s %s, this one is %s; starting from "
                   "fresh weights\n",
                   name_.c_str(), variant_what_.c_str(), it->second.c_str(), variant_what_.c_str(),
                   variant_.c_str());
      return Status();
    }
  }
  return load_network(in);
}

const void* NetworkResource::find_interface(std::string_view id) const {
  return id == CounterSource::kInterfaceId ? static_cast<const CounterSource*>(this) : nullptr;
}

void NetworkResource::add_counters(std::map<std::string, int64_t>& out) const {
  out["gradient_steps"] += gradient_steps_;
}

}  // namespace mf::kit
