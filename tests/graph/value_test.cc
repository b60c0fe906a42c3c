#include "graph/value.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace mf {
namespace {

TEST(MetricRecord, AnIndexOutsideTheRecordThrowsNamingTheRecord) {
  MetricRecord m;
  m.add("loss");
  m.add("grad_norm");
  m.set(1, 2.5);
  EXPECT_EQ(m.get(1), 2.5);
  for (int bad : {2, -1}) {
    try {
      m.set(bad, 1.0);
      ADD_FAILURE() << "set(" << bad << ") did not throw";
    } catch (const std::out_of_range& e) {
      EXPECT_EQ(std::string(e.what()), "metric record: index " + std::to_string(bad) +
                                           " of a record of 2 values (loss, grad_norm)");
    }
    EXPECT_THROW((void)m.get(bad), std::out_of_range);
  }
  EXPECT_EQ(m.get(0), 0.0);
  EXPECT_EQ(m.get(1), 2.5);
}

}  // namespace
}  // namespace mf
