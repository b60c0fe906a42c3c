// Reading untrusted JSON text: out-of-range numbers and unbounded nesting are errors, not
// aborts or stack overflows (issue 13 rows 1 and 4).
#include "base/json_read.h"

#include <gtest/gtest.h>

#include <string>

namespace mf {
namespace {

TEST(JsonRead, NumberOutsideDoubleRangeIsAnError) {
  Result<nlohmann::json> r = parse_json(R"({"x": [1, 1e309]})");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(),
            "number overflow parsing '1e309' (a number must lie within the range of a double, "
            "about 1.8e308)");
}

TEST(JsonRead, NestingBeyondTheBoundIsAnError) {
  const auto nested = [](int levels) {
    return std::string(static_cast<size_t>(levels), '[') +
           std::string(static_cast<size_t>(levels), ']');
  };
  EXPECT_TRUE(parse_json(nested(kMaxJsonDepth)).ok());
  Result<nlohmann::json> r = parse_json(nested(kMaxJsonDepth + 1));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "arrays and objects nest deeper than 256 levels");
  EXPECT_FALSE(parse_json(nested(100000)).ok());
  EXPECT_FALSE(parse_json("{\"a\": " + nested(300) + "}").ok());
}

TEST(JsonRead, MalformedTextSaysWhere) {
  Result<nlohmann::json> r = parse_json("{\"a\": }");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("line 1, column 7"), std::string::npos)
      << r.status().message();
}

}  // namespace
}  // namespace mf
