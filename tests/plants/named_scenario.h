// The plant suites' scenarios by name.
#ifndef FMPC_TESTS_PLANTS_NAMED_SCENARIO_H_
#define FMPC_TESTS_PLANTS_NAMED_SCENARIO_H_

#include "absl/status/statusor.h"
#include "gtest/gtest.h"
#include "plants/scenario.h"

namespace fmpc::testing {

// FindScenario(name); a name it does not know fails the test.
inline Scenario NamedScenario(const char* name) {
  absl::StatusOr<Scenario> s = FindScenario(name);
  EXPECT_TRUE(s.ok()) << s.status();
  return *s;
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_PLANTS_NAMED_SCENARIO_H_
