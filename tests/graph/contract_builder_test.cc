// Contracts built from declarations: port handles at their declared positions, parameters read
// by declaration, and every name the contract lacks refused at open (never read as port 0; a
// resource's parameters by name too).
#include "graph/contract_builder.h"

#include <gtest/gtest.h>

#include "graph/core/core_ops.h"
#include "graph/registry.h"
#include "graph/runtime.h"
#include "graph/testing/harness.h"
#include "graph/testing/testing_ops.h"

namespace mf {
namespace {

::testing::AssertionResult Contains(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "'" << part << "' not in: " << text;
}

// Reads the input port and the parameter named by its own parameters, by name, in open(); and,
// when `stray` is set, a handle and a declaration its contract does not list.
class LookupOp : public Operator {
 public:
  static constexpr In kX = In::f32(0, "x", "R", "first input");
  static constexpr In kY = In::f32(1, "y", "R", "second input");
  static constexpr Out kOut = Out::f32(0, "out", "R", "copy of the port read");
  static constexpr Param<std::string> kPort = string_param("port", "x", "input read by name");
  static constexpr Param<std::string> kParam =
      string_param("param", "gain", "parameter read by name");
  static constexpr Param<double> kGain = float_param("gain", 2.0, "a float parameter");
  static constexpr Param<std::string> kStray = choice_param(
      "stray", "none", {"none", "handle", "declaration"}, "read something the contract lacks");
  static constexpr In kUnlisted = In::f32(2, "unlisted", "R", "not in the contract");
  static constexpr Param<int64_t> kUnlistedParam = int_param("unlisted", 0, "not in the contract");

  static OperatorContract contract() {
    return ContractBuilder("contract_test.lookup", "reads ports and parameters by name")
        .inputs({kX, kY})
        .outputs({kOut})
        .params(kPort, kParam, kGain, kStray);
  }

  Status open(OpenContext& ctx) override {
    ctx.out(kOut).resize(DType::kF32, ctx.in(ctx.param(kPort)).shape());
    gain_ = ctx.param_double(ctx.param(kParam));
    const std::string stray = ctx.param(kStray);
    if (stray == "handle") (void)ctx.in(kUnlisted);
    if (stray == "declaration") (void)ctx.param(kUnlistedParam);
    return Status();
  }
  Status process(ProcessContext& ctx) override {
    const Tensor& x = ctx.in(kX);
    for (int64_t i = 0; i < x.numel(); ++i)
      ctx.out(kOut).f32()[i] = static_cast<float>(gain_) * x.f32()[i];
    return Status();
  }

 private:
  double gain_ = 0.0;
};

Registry& lookup_registry() {
  static Registry* reg = [] {
    auto* r = new Registry();
    (void)register_core_operators(*r);
    (void)testing::register_testing_operators(*r);
    (void)r->add_operator<LookupOp>();
    return r;
  }();
  return *reg;
}

Status open_lookup(nlohmann::json params) {
  Tensor t(DType::kF32, Shape{3});
  for (int i = 0; i < 3; ++i) t.f32()[i] = static_cast<float>(i);
  testing::OperatorHarness h("contract_test.lookup", std::move(params), &lookup_registry());
  h.input("x", t).input("y", t);
  Status st = h.run();
  if (st.ok() && h.output("out").f32()[2] != 4.0f) return Status::error("wrong output");
  return st;
}

TEST(ContractBuilder, KnownNamesOpenAndRun) {
  Status st = open_lookup(nlohmann::json::object());
  EXPECT_TRUE(st.ok()) << st.message();
}

TEST(ContractBuilder, UnknownPortNameFailsOpenNamingNodeOperatorAndPort) {
  Status st = open_lookup({{"port", "bogus"}});
  ASSERT_FALSE(st.ok());
  EXPECT_TRUE(Contains(st.message(), "node 'op' (contract_test.lookup)"));
  EXPECT_TRUE(Contains(st.message(), "input port 'bogus' is not in the contract"));
  EXPECT_TRUE(Contains(st.message(), "inputs: 'x', 'y'"));
}

TEST(ContractBuilder, UnknownParameterNameFailsOpenNamingNodeOperatorAndParameter) {
  Status st = open_lookup({{"param", "gian"}});
  ASSERT_FALSE(st.ok());
  EXPECT_TRUE(Contains(st.message(), "node 'op' (contract_test.lookup)"));
  EXPECT_TRUE(Contains(st.message(), "parameter 'gian' is not in the contract"));
  EXPECT_TRUE(Contains(st.message(), "parameters: 'port', 'param', 'gain', 'stray'"));
}

// A resource reading parameter "size" by name, which its contract spells "sise".
class SizeReader : public Resource {
 public:
  Status open(const ResourceContext& ctx) override {
    size = ctx.param_int("size");
    return Status();
  }
  int64_t size = 0;
};

TEST(ContractBuilder, UnknownResourceParameterNameFailsOpenNamingResourceAndParameter) {
  Registry reg;
  ASSERT_TRUE(register_core_operators(reg).ok());
  ResourceContract rc;
  rc.type_key = "contract_test.reader";
  rc.params = params_of(int_param("sise", 1, "the typo"));
  ASSERT_TRUE(reg.add_resource(rc, resource_factory_of<SizeReader>()).ok());
  const nlohmann::json j = {{"pipeline", "reader"},
                            {"resources", {{"r", {{"type", "contract_test.reader"}}}}},
                            {"graphs", {{"main", {{{"id", "c"}, {"op", "core.constant"}}}}}},
                            {"schedule", {{"episodes", 1}, {"episode", {"main"}}}}};
  auto p = load_pipeline_json(j, reg);
  ASSERT_TRUE(p.ok()) << format_diagnostics(p.diagnostics);
  auto rt = Runtime::create(p.pipeline);
  ASSERT_FALSE(rt.ok());
  EXPECT_TRUE(Contains(rt.status().message(), "resource 'r' (contract_test.reader)"));
  EXPECT_TRUE(Contains(rt.status().message(),
                       "parameter 'size' is not in the contract; parameters: 'sise'"));
}

TEST(ContractBuilder, ParameterReadAsAnotherKindFailsOpen) {
  // "port" is a string parameter; reading it with param_double is a mistake, not 0.0.
  Status st = open_lookup({{"param", "port"}});
  ASSERT_FALSE(st.ok());
  EXPECT_TRUE(Contains(st.message(), "parameter 'port' is string, read as float"));
}

TEST(ContractBuilder, HandleAndDeclarationMissingFromTheContractFailOpen) {
  Status st = open_lookup({{"stray", "handle"}});
  ASSERT_FALSE(st.ok());
  EXPECT_TRUE(Contains(st.message(), "input port 'unlisted' (index 2) is not in the contract"));
  st = open_lookup({{"stray", "declaration"}});
  ASSERT_FALSE(st.ok());
  EXPECT_TRUE(Contains(st.message(), "parameter 'unlisted' is not in the contract"));
}

TEST(ContractBuilder, DeclarationsOutOfPositionAreRefusedAtRegistration) {
  Registry reg;
  OperatorContract swapped =
      ContractBuilder("contract_test.swapped", "").inputs({LookupOp::kY, LookupOp::kX});
  Status st = reg.add_operator(swapped, operator_factory_of<LookupOp>());
  ASSERT_FALSE(st.ok());
  EXPECT_TRUE(
      Contains(st.message(), "input port 'y' is declared at index 1 but stands at position 0"));
  EXPECT_EQ(reg.find_operator("contract_test.swapped"), nullptr);
  EXPECT_TRUE(reg.add_operator<LookupOp>().ok());
}

TEST(ContractBuilder, DeclarationsBecomeTheSpecs) {
  const PortSpec p = In::i32(3, "a", "E, N, 6*N", "doc").optional().spec();
  EXPECT_EQ(p.type_key, "tensor.i32");
  EXPECT_EQ(p.shape, (std::vector<std::string>{"E", "N", "6*N"}));
  EXPECT_TRUE(p.optional);
  EXPECT_EQ(p.declared_index, 3);
  EXPECT_TRUE(Out::scalar(0, "s", "").spec().shape.empty());

  const ParamSpec i = int_param("n", 4, "count").range(1, 64).spec();
  EXPECT_EQ(i.kind, ParamKind::kInt);
  EXPECT_EQ(i.default_value->dump(), "4");
  EXPECT_EQ(describe_param(i), "int in [1, 64]");
  const ParamSpec r = int_param("party", 0, "").required().spec();
  EXPECT_FALSE(r.default_value.has_value());
  const ParamSpec c = choice_param("mode", "train", {"train", "final"}, "").spec();
  EXPECT_EQ(nlohmann::json(c.choices).dump(), R"(["train","final"])");
  const ParamSpec a = float_array_param("v", {1.0, 0.5}, "").range(0.0, 1.0).spec();
  EXPECT_EQ(a.default_value->dump(), "[1.0,0.5]");
  EXPECT_EQ(json_param("j", R"({"k": [1, 2]})", "").spec().default_value->at("k")[1], 2);
  const ResourceUse u = Uses{"env", "env.simple_spread", Access::kWrite, "doc"}.spec();
  EXPECT_EQ(u.slot, "env");
  EXPECT_EQ(u.access, Access::kWrite);
}

TEST(ContractBuilder, MalformedJsonDefaultIsRefusedAtRegistration) {
  Registry reg;
  OperatorContract c =
      ContractBuilder("contract_test.bad_json", "").params(json_param("j", "{oops", ""));
  Status st = reg.add_operator(c, operator_factory_of<LookupOp>());
  ASSERT_FALSE(st.ok());
  EXPECT_TRUE(Contains(st.message(), "default of parameter 'j' is not valid JSON"));
}

}  // namespace
}  // namespace mf
