// Scale for wall-time budgets in tests that are meant to be "far more than the work needs".
//
// Sanitizer builds (FMPC_SANITIZE=address|thread, which define FMPC_SANITIZE_address /
// FMPC_SANITIZE_thread) run the same code many times slower: measured in
// docs/SANITIZERS_AND_FUZZING.md (Nmpc.ManyCallsOnOneControllerKeepConverging, ASan + UBSan
// 14x the normal build at the same load). A budget that only exists so that a test cannot
// hang, or that must be generous relative to one solve, is multiplied by kSanitizerTimeScale;
// budgets that a test checks on purpose (a deadline that must be honoured) are not.
#ifndef FMPC_TESTING_SANITIZER_TIME_SCALE_H_
#define FMPC_TESTING_SANITIZER_TIME_SCALE_H_

namespace fmpc::testing {

#if defined(FMPC_SANITIZE_address) || defined(FMPC_SANITIZE_thread)
inline constexpr double kSanitizerTimeScale = 10.0;
#else
inline constexpr double kSanitizerTimeScale = 1.0;
#endif

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_SANITIZER_TIME_SCALE_H_
