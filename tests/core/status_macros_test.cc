#include "core/base/status_macros.h"

#include <gtest/gtest.h>

namespace fmpc {
namespace {

absl::StatusOr<int> Half(int x) {
  if (x % 2 != 0) return absl::InvalidArgumentError("x: must be even");
  return x / 2;
}

absl::StatusOr<int> Quarter(int x) {
  FMPC_ASSIGN_OR_RETURN(int h, Half(x));
  FMPC_ASSIGN_OR_RETURN(int q, Half(h));
  return q;
}

absl::Status CheckQuarter(int x) {
  FMPC_RETURN_IF_ERROR(Quarter(x).status());
  return absl::OkStatus();
}

TEST(StatusMacros, PropagateTheFirstError) {
  EXPECT_EQ(*Quarter(8), 2);
  EXPECT_EQ(Quarter(6).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CheckQuarter(6).message(), "x: must be even");
  EXPECT_TRUE(CheckQuarter(4).ok());
}

}  // namespace
}  // namespace fmpc
