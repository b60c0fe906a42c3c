// Tensor and StateDict at the edge of what memory and int64 can hold (issue 13 rows 5 and 6).
#include "base/tensor.h"

#include <gtest/gtest.h>

#include <new>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "base/state_dict.h"

namespace mf {
namespace {

constexpr int64_t k2p40 = int64_t{1} << 40;

// 2^40 x 2^40 elements wrapped to 0 and the tensor "succeeded" with no memory.
TEST(Tensor, ShapeWhoseByteSizeOverflowsIsRefusedNotWrapped) {
  EXPECT_EQ(Shape({k2p40, k2p40}).checked_numel(), std::nullopt);
  EXPECT_EQ(Shape({int64_t{1} << 62}).checked_numel(), std::nullopt);  // x 4 bytes overflows
  EXPECT_EQ(Shape({3, -1}).checked_numel(), std::nullopt);
  EXPECT_EQ(Shape({3, 4}).checked_numel(), 12);
  EXPECT_EQ(Shape().checked_numel(), 1);
  Tensor t(DType::kF32, Shape{2, 3});
  EXPECT_THROW(t.resize(Shape{k2p40, k2p40}), std::length_error);
  EXPECT_EQ(t.shape(), (Shape{2, 3}));  // unchanged
  EXPECT_EQ(t.numel(), 6);
}

// The aligned allocation's failure was never checked: memset wrote through a null pointer.
TEST(Tensor, AllocationThatCannotBeHadThrowsBadAlloc) {
  Tensor t;
  EXPECT_THROW(t.resize(DType::kF32, Shape{int64_t{1} << 60}), std::bad_alloc);  // 4 EiB
  EXPECT_EQ(t.numel(), 0);
}

// A crafted checkpoint tensor: the shape is checked against the data before allocating.
TEST(StateDict, CraftedShapeIsRefusedBeforeAllocating) {
  auto state = [](nlohmann::json shape, nlohmann::json data) {
    return nlohmann::json{
        {"tensors", {{"w", {{"dtype", "f32"}, {"shape", shape}, {"data", data}}}}}};
  };
  Result<StateDict> huge = StateDict::from_json(state({k2p40, 1}, {0}));
  ASSERT_FALSE(huge.ok());
  EXPECT_EQ(huge.status().message(),
            "state tensor 'w': data size 1 does not match shape [1099511627776, 1]");
  // Wrapping to 0 elements matched empty data before.
  EXPECT_FALSE(StateDict::from_json(state({k2p40, k2p40}, nlohmann::json::array())).ok());
  EXPECT_FALSE(StateDict::from_json(state({-1, -1}, {0})).ok());
  Result<StateDict> deep = StateDict::from_json(state({1, 1, 1, 1, 1, 1, 1}, {0}));
  ASSERT_FALSE(deep.ok());
  EXPECT_NE(deep.status().message().find("rank 7"), std::string::npos);
  EXPECT_TRUE(StateDict::from_json(state({2, 1}, {0, 0})).ok());
}

}  // namespace
// A runtime's save_state merges each resource's state into the checkpoint's by moving it, so a
// network's tensors are never held twice while a checkpoint is written.
TEST(StateDict, MergePrefixedMovesTheTensorsOfAnExpiringDict) {
  StateDict part;
  part.tensors["w"] = Tensor(DType::kF32, Shape{1000});
  part.tensors["w"].f32()[7] = 2.5f;
  part.ints["step"] = 3;
  const float* data = part.tensors["w"].f32();
  StateDict all;
  all.merge_prefixed("resources.actor", std::move(part));
  ASSERT_EQ(all.tensors.count("resources.actor.w"), 1u);
  EXPECT_EQ(all.tensors.at("resources.actor.w").f32(), data);  // the same buffer, not a copy
  EXPECT_EQ(all.tensors.at("resources.actor.w").f32()[7], 2.5f);
  EXPECT_EQ(all.ints.at("resources.actor.step"), 3);
  EXPECT_TRUE(part.empty());  // NOLINT(bugprone-use-after-move): moved-from is documented empty
  StateDict copy_source;
  copy_source.tensors["v"] = Tensor(DType::kF32, Shape{4});
  all.merge_prefixed("x", copy_source);  // the const& overload copies
  EXPECT_NE(all.tensors.at("x.v").f32(), copy_source.tensors.at("v").f32());
}

}  // namespace mf
