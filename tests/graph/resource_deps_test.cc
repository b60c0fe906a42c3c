// Resource dependencies as data: contracts declare them (and the registry refuses malformed
// declarations), validation refuses a missing dependency, one of the wrong kind and a cycle
// (pointer and message), the runtime opens dependencies first (name order otherwise) and hands
// them to open() through interface ids; interface lookup of an unknown id is nullptr.
#include "graph/resource_deps.h"

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "graph/core/core_ops.h"
#include "graph/operator.h"
#include "graph/pipeline.h"
#include "graph/registry.h"
#include "graph/runtime.h"
#include "graph/testing/matchers.h"

namespace mf {
namespace {

using nlohmann::json;
using testing::HasDiagnostic;

// The capability the test resources exchange: one number.
struct Level {
  static constexpr std::string_view kInterfaceId = "test.level";
  int64_t value = 0;
};

std::vector<std::string>& open_log() {
  static std::vector<std::string> log;
  return log;
}

ParamSpec string_param(std::string name, std::string def) {
  ParamSpec p;
  p.name = std::move(name);
  p.kind = ParamKind::kString;
  p.default_value = std::move(def);
  return p;
}

ParamSpec int_param(std::string name, int64_t def) {
  ParamSpec p;
  p.name = std::move(name);
  p.kind = ParamKind::kInt;
  p.default_value = def;
  return p;
}

// test.source: provides Level = its `value`.
class SourceResource : public Resource {
 public:
  Status open(const ResourceContext& ctx) override {
    open_log().push_back(ctx.name);
    level_.value = ctx.param_int("value");
    return Status();
  }
  const void* find_interface(std::string_view id) const override {
    return id == Level::kInterfaceId ? &level_ : nullptr;
  }

 private:
  Level level_;
};

// test.relay: depends on a Level through `upstream` and provides upstream + 1.
class RelayResource : public Resource {
 public:
  Status open(const ResourceContext& ctx) override {
    open_log().push_back(ctx.name);
    auto up = ctx.dependency<Level>("upstream");
    if (!up.ok()) return up.status();
    level_.value = up.value()->value + 1;
    return Status();
  }
  const void* find_interface(std::string_view id) const override {
    return id == Level::kInterfaceId ? &level_ : nullptr;
  }

 private:
  Level level_;
};

// test.plain: no capabilities.
class PlainResource : public Resource {
 public:
  Status open(const ResourceContext& ctx) override {
    open_log().push_back(ctx.name);
    return Status();
  }
};

// test.liar: declares test.level in its contract but find_interface never answers.
class LiarResource : public Resource {};

// test.read_level: outputs the Level of whatever resource its slot `src` ("*") is bound to,
// found by interface id (the operator does not know the resource's type).
class ReadLevelOp : public Operator {
 public:
  Status open(OpenContext& ctx) override {
    auto level = ctx.require_interface<Level>("src");
    if (!level.ok()) return level.status();
    level_ = level.value();
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    ctx.out(0).f32()[0] = static_cast<float>(level_->value);
    return Status();
  }

 private:
  const Level* level_ = nullptr;
};

Registry& deps_registry() {
  static Registry* reg = [] {
    auto* r = new Registry();
    EXPECT_TRUE(register_core_operators(*r).ok());
    ResourceContract source;
    source.type_key = "test.source";
    source.params = {int_param("value", 1)};
    source.provides = {"test.level"};
    EXPECT_TRUE(r->add_resource(source, resource_factory_of<SourceResource>()).ok());
    ResourceContract relay;
    relay.type_key = "test.relay";
    relay.params = {string_param("upstream", "source")};
    relay.dependencies = {{"upstream", "test.level", "where the level comes from"}};
    relay.provides = {"test.level"};
    EXPECT_TRUE(r->add_resource(relay, resource_factory_of<RelayResource>()).ok());
    ResourceContract plain;
    plain.type_key = "test.plain";
    EXPECT_TRUE(r->add_resource(plain, resource_factory_of<PlainResource>()).ok());
    ResourceContract liar;
    liar.type_key = "test.liar";
    liar.provides = {"test.level"};
    EXPECT_TRUE(r->add_resource(liar, resource_factory_of<LiarResource>()).ok());
    OperatorContract read;
    read.name = "test.read_level";
    read.outputs = {PortSpec{"out", std::string(kTypeTensorF32), {"1"}, "the level", false}};
    read.resources = {ResourceUse{"src", "*", Access::kRead, "any resource providing test.level"}};
    EXPECT_TRUE(r->add_operator(read, operator_factory_of<ReadLevelOp>()).ok());
    return r;
  }();
  return *reg;
}

json with_resources(json resources) {
  return json{{"resources", std::move(resources)},
              {"graphs", {{"main", {{{"id", "c"}, {"op", "core.constant"}}}}}}};
}

LoadResult load(const json& j) {
  return load_pipeline_json(j, deps_registry());
}

// ---- contracts ------------------------------------------------------------------------------

Status add(ResourceContract c) {
  Registry r;
  return r.add_resource(std::move(c), resource_factory_of<PlainResource>());
}

ResourceContract relay_like() {
  ResourceContract c;
  c.type_key = "test.user";
  c.params = {string_param("env", "env"), int_param("count", 1)};
  c.dependencies = {{"env", "mf.env_shape", "the env"}};
  return c;
}

TEST(ResourceContract, AcceptsAWellFormedDependency) {
  EXPECT_TRUE(add(relay_like()).ok());
}

TEST(ResourceContract, RefusesADependencyOnAnUndeclaredParameter) {
  ResourceContract c = relay_like();
  c.dependencies[0].param = "envv";
  Status s = add(c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("dependency through parameter 'envv': no such parameter"),
            std::string::npos)
      << s.message();
}

TEST(ResourceContract, RefusesADependencyOnANonStringParameter) {
  ResourceContract c = relay_like();
  c.dependencies[0].param = "count";
  Status s = add(c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("the parameter is int, expected string"), std::string::npos)
      << s.message();
}

TEST(ResourceContract, RefusesAnEmptyOrMalformedCapability) {
  ResourceContract c = relay_like();
  c.dependencies[0].capability = "";
  Status s = add(c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("empty capability id"), std::string::npos) << s.message();
  c.dependencies[0].capability = "Env Shape";
  s = add(c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("capability id 'Env Shape' must be domain.snake_name"),
            std::string::npos)
      << s.message();
}

TEST(ResourceContract, RefusesADuplicateDependencyAndBadProvides) {
  ResourceContract c = relay_like();
  c.dependencies.push_back(c.dependencies[0]);
  Status s = add(c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("declared as a dependency twice"), std::string::npos) << s.message();
  c = relay_like();
  c.provides = {"mf.env_shape", "mf.env_shape"};
  s = add(c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("provided twice"), std::string::npos) << s.message();
  c.provides = {"noshape"};
  s = add(c);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("provided capability id 'noshape'"), std::string::npos) << s.message();
}

// ---- validation ------------------------------------------------------------------------------

TEST(ResourceDeps, AValidChainValidates) {
  auto r = load(
      with_resources({{"source", {{"type", "test.source"}}}, {"relay", {{"type", "test.relay"}}}}));
  EXPECT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
}

TEST(ResourceDeps, RefusesAMissingDependencyWithPointerAndNearestNames) {
  auto r = load(
      with_resources({{"source", {{"type", "test.source"}}},
                      {"relay", {{"type", "test.relay"}, {"params", {{"upstream", "sorce"}}}}}}));
  ASSERT_FALSE(r.ok());
  ASSERT_TRUE(HasDiagnostic(r.diagnostics, "/resources/relay/params/upstream",
                            "parameter 'upstream' of resource 'relay' names 'sorce', which is not "
                            "a resource of the pipeline"));
  const Diagnostic& d = r.diagnostics[0];
  EXPECT_EQ(d.param, "upstream");
  EXPECT_NE(d.message.find("resources: source"), std::string::npos) << d.message;
  // The expectation names the resources that do provide the capability.
  EXPECT_NE(d.expected.find("providing the capability 'test.level': one of source, relay"),
            std::string::npos)
      << d.expected;
  EXPECT_EQ(r.diagnostics.size(), 1u) << format_diagnostics(r.diagnostics);
}

TEST(ResourceDeps, RefusesADependencyOfTheWrongKind) {
  auto r = load(
      with_resources({{"plain", {{"type", "test.plain"}}},
                      {"source", {{"type", "test.source"}}},
                      {"relay", {{"type", "test.relay"}, {"params", {{"upstream", "plain"}}}}}}));
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/resources/relay/params/upstream",
                            "resource 'plain' is of type test.plain, which does not provide the "
                            "capability 'test.level'"));
  EXPECT_EQ(r.diagnostics.size(), 1u) << format_diagnostics(r.diagnostics);
}

TEST(ResourceDeps, DescribesFrameworkCapabilitiesInWords) {
  EXPECT_EQ(describe_capability("mf.env_shape"),
            "an environment (agents, observation layout, action space) ('mf.env_shape')");
  EXPECT_EQ(describe_capability("x.y"), "the capability 'x.y'");
}

TEST(ResourceDeps, RefusesACycleNamingIt) {
  auto r = load(with_resources({{"a", {{"type", "test.relay"}, {"params", {{"upstream", "b"}}}}},
                                {"b", {{"type", "test.relay"}, {"params", {{"upstream", "a"}}}}}}));
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/resources/a/params/upstream",
                            "resource dependency cycle: a -> b -> a"));
  EXPECT_EQ(r.diagnostics.size(), 1u) << format_diagnostics(r.diagnostics);
}

TEST(ResourceDeps, RefusesASelfDependency) {
  auto r = load(with_resources({{"a", {{"type", "test.relay"}, {"params", {{"upstream", "a"}}}}}}));
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/resources/a/params/upstream",
                            "resource dependency cycle: a -> a"));
}

TEST(ResourceDeps, ReportsEveryProblemAtOnce) {
  auto r =
      load(with_resources({{"a", {{"type", "test.relay"}, {"params", {{"upstream", "b"}}}}},
                           {"b", {{"type", "test.relay"}, {"params", {{"upstream", "a"}}}}},
                           {"c", {{"type", "test.relay"}, {"params", {{"upstream", "nowhere"}}}}},
                           {"d", {{"type", "test.relay"}, {"params", {{"upstream", "p"}}}}},
                           {"p", {{"type", "test.plain"}}}}));
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/resources/a/params/upstream", "cycle: a -> b -> a"));
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/resources/c/params/upstream",
                            "names 'nowhere', which is not a resource"));
  EXPECT_TRUE(HasDiagnostic(r.diagnostics, "/resources/d/params/upstream",
                            "resource 'p' is of type test.plain"));
  EXPECT_EQ(r.diagnostics.size(), 3u) << format_diagnostics(r.diagnostics);
}

// ---- runtime -----------------------------------------------------------------------------------

TEST(ResourceDeps, WithoutDependenciesResourcesOpenInNameOrder) {
  auto r = load(with_resources({{"c", {{"type", "test.plain"}}},
                                {"a", {{"type", "test.source"}}},
                                {"b", {{"type", "test.plain"}}}}));
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  open_log().clear();
  auto rt = Runtime::create(r.pipeline, {});
  ASSERT_TRUE(rt.ok()) << rt.status().message();
  EXPECT_EQ(open_log(), (std::vector<std::string>{"a", "b", "c"}));
}

TEST(ResourceDeps, DependenciesOpenFirstAndReachOpen) {
  // a_top -> m_mid -> z_base; n_plain is independent and keeps its name-order place.
  auto r = load(
      with_resources({{"a_top", {{"type", "test.relay"}, {"params", {{"upstream", "m_mid"}}}}},
                      {"m_mid", {{"type", "test.relay"}, {"params", {{"upstream", "z_base"}}}}},
                      {"n_plain", {{"type", "test.plain"}}},
                      {"z_base", {{"type", "test.source"}, {"params", {{"value", 40}}}}}}));
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto order = resource_open_order(*r.pipeline);
  ASSERT_TRUE(order.ok());
  open_log().clear();
  auto rt = Runtime::create(r.pipeline, {});
  ASSERT_TRUE(rt.ok()) << rt.status().message();
  EXPECT_EQ(open_log(), (std::vector<std::string>{"n_plain", "z_base", "m_mid", "a_top"}));
  const Level* top = interface_cast<Level>(rt.value()->resource("a_top"));
  ASSERT_NE(top, nullptr);
  EXPECT_EQ(top->value, 42);  // 40 + 1 + 1: each relay saw its opened upstream
}

TEST(ResourceDeps, RuntimeRefusesACycleThatSkippedValidation) {
  auto r = load(with_resources({{"a", {{"type", "test.relay"}, {"params", {{"upstream", "b"}}}}},
                                {"b", {{"type", "test.source"}}}}));
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto edited = std::make_shared<Pipeline>(*r.pipeline);
  // b becomes a relay on a: a -> b -> a, never validated.
  edited->resources[1].type = "test.relay";
  edited->resources[1].entry = deps_registry().acquire_resource("test.relay");
  edited->resources[1].params = {{"upstream", "a"}};
  open_log().clear();
  auto rt = Runtime::create(edited, {});
  ASSERT_FALSE(rt.ok());
  EXPECT_NE(rt.status().message().find("resource dependency cycle: a -> b -> a"), std::string::npos)
      << rt.status().message();
  EXPECT_TRUE(open_log().empty());
}

TEST(ResourceDeps, RuntimeRefusesACapabilityTheInstanceDoesNotAnswer) {
  auto r = load(with_resources({{"liar", {{"type", "test.liar"}}}}));
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto rt = Runtime::create(r.pipeline, {});
  ASSERT_FALSE(rt.ok());
  EXPECT_NE(rt.status().message().find(
                "resource 'liar' (test.liar): the contract declares capability 'test.level'"),
            std::string::npos)
      << rt.status().message();
}

// ---- interface lookup ------------------------------------------------------------------------

json reading(const std::string& resource) {
  return json{
      {"resources",
       {{"source", {{"type", "test.source"}, {"params", {{"value", 7}}}}},
        {"relay", {{"type", "test.relay"}}},
        {"plain", {{"type", "test.plain"}}}}},
      {"graphs",
       {{"main", {{{"id", "read"}, {"op", "test.read_level"}, {"uses", {{"src", resource}}}}}}}}};
}

TEST(InterfaceLookup, OperatorsReachACapabilityByInterfaceId) {
  auto r = load(reading("relay"));
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto rt = Runtime::create(r.pipeline, {});
  ASSERT_TRUE(rt.ok()) << rt.status().message();
  ASSERT_TRUE(rt.value()->run_graph("main").ok());
  EXPECT_EQ(rt.value()->output("main", "read", "out")->tensor.f32()[0], 8.0f);
}

TEST(InterfaceLookup, OperatorRefusesAResourceWithoutTheCapability) {
  auto r = load(reading("plain"));
  ASSERT_TRUE(r.ok()) << format_diagnostics(r.diagnostics);
  auto rt = Runtime::create(r.pipeline, {});
  ASSERT_FALSE(rt.ok());
  EXPECT_NE(rt.status().message().find("resource slot 'src' of node 'read' is bound to a "
                                       "resource that does not provide the capability "
                                       "'test.level'"),
            std::string::npos)
      << rt.status().message();
}

TEST(InterfaceLookup, UnknownIdIsNullptr) {
  SourceResource source;
  PlainResource plain;
  EXPECT_EQ(source.find_interface("test.other"), nullptr);
  EXPECT_EQ(source.find_interface(""), nullptr);
  EXPECT_NE(source.find_interface("test.level"), nullptr);
  EXPECT_EQ(plain.find_interface("test.level"), nullptr);
  EXPECT_EQ(interface_cast<Level>(static_cast<const Resource*>(&plain)), nullptr);
  EXPECT_EQ(interface_cast<Level>(static_cast<const Resource*>(nullptr)), nullptr);
}

TEST(InterfaceLookup, DependencyErrorsNameResourceParameterAndCapability) {
  PlainResource plain;
  ResourceContext ctx;
  ctx.name = "relay";
  ctx.type_key = "test.relay";
  ctx.dependencies.push_back({"upstream", "test.level", "p", &plain});
  auto wrong = ctx.dependency<Level>("upstream");
  ASSERT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.status().message(),
            "resource 'relay': parameter 'upstream' names 'p', which does not provide the "
            "capability 'test.level'");
  auto undeclared = ctx.dependency<Level>("source");
  ASSERT_FALSE(undeclared.ok());
  EXPECT_NE(undeclared.status().message().find("declares no dependency through parameter 'source'"),
            std::string::npos);
}

}  // namespace
}  // namespace mf
