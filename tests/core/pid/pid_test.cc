#include "core/pid/pid.h"

#include <cmath>
#include <vector>

#include "gtest/gtest.h"

namespace fmpc {
namespace {

// `tuning` at sample time `ts`, the other options their defaults.
PidOptions Options(const PidTuning& tuning, double ts) {
  PidOptions o;
  o.tuning = tuning;
  o.ts = ts;
  return o;
}

PidController Make(const PidOptions& o) {
  absl::StatusOr<PidController> pid = PidController::Create(o);
  EXPECT_TRUE(pid.ok()) << pid.status();
  return *pid;
}

TEST(Pid, VelocityFormPiEqualsPositionForm) {
  PidOptions o = Options({2.0, 5.0, 0.0, 10.0}, 0.5);
  PidController pid = Make(o);
  pid.Reset(1.0, 0.0, 0.0);
  const std::vector<double> y = {0.3, -0.2, 0.7, 1.1, 0.4, 0.0, -0.5};
  double integral = 0.0;
  for (double yk : y) {
    const double e = 1.0 - yk;  // set point 1
    integral += e * o.ts;
    const double expected = 1.0 + o.tuning.kc * (e - 0.0) + o.tuning.kc / o.tuning.tau_i * integral;
    EXPECT_NEAR(*pid.Update(1.0, yk), expected, 1e-12);
  }
}

TEST(Pid, NoDerivativeKickOnSetpointStep) {
  PidOptions o = Options({1.5, 4.0, 2.0, 8.0}, 1.0);
  PidController pid = Make(o);
  pid.Reset(0.0, 0.0, 0.0);
  // Set point step of 1 with a constant measurement: P + I only.
  EXPECT_NEAR(*pid.Update(1.0, 0.0), 1.5 * (1.0 + 1.0 / 4.0), 1e-12);
}

TEST(Pid, FilteredDerivativeOpposesRisingMeasurement) {
  PidOptions o = Options({1.0, 1e9, 2.0, 4.0}, 1.0);  // essentially PD
  PidController pid = Make(o);
  pid.Reset(0.0, 0.0, 0.0);
  // A measurement ramp: derivative term pushes the input down more than P alone would.
  const double u1 = *pid.Update(0.0, 1.0);
  EXPECT_LT(u1, -1.0);
  // Filter: τD/(Tf + Ts) = 2/1.5 of the measurement increment, not τD/Ts = 2.
  EXPECT_NEAR(u1, -1.0 - 2.0 / 1.5, 1e-8);  // plus Ts/τI·e = 1e-9 of integral action
}

TEST(Pid, AntiWindupLeavesTheBoundAsSoonAsTheErrorReverses) {
  PidOptions o = Options({1.0, 2.0, 0.0, 10.0}, 1.0);
  o.u_min = -1.0;
  o.u_max = 1.0;
  PidController pid = Make(o);
  pid.Reset(0.0, 0.0, 0.0);
  // A long, large positive error: the input saturates at u_max.
  for (int k = 0; k < 100; ++k) EXPECT_LE(*pid.Update(10.0, 0.0), 1.0);
  EXPECT_EQ(pid.input(), 1.0);
  // The error reverses: a position-form PI with a wound-up integral would stay at u_max for
  // ~100 samples; the velocity form moves off the bound at once.
  const double u = *pid.Update(-0.5, 0.0);
  EXPECT_LT(u, 1.0);
}

TEST(Pid, RespectsRateLimitAndTracksAppliedInput) {
  PidOptions o = Options({100.0, 1.0, 0.0, 10.0}, 1.0);
  o.du_max = 0.25;
  PidController pid = Make(o);
  pid.Reset(0.0, 0.0, 0.0);
  EXPECT_NEAR(*pid.Update(1.0, 0.0), 0.25, 1e-12);
  pid.TrackAppliedInput(0.1);  // someone clamped further
  EXPECT_NEAR(*pid.Update(1.0, 0.0), 0.35, 1e-12);
}

TEST(Pid, RejectsBadOptionsAndInputs) {
  PidOptions o;
  o.tuning.tau_i = 0.0;
  EXPECT_EQ(PidController::Create(o).status().code(), absl::StatusCode::kInvalidArgument);
  o = PidOptions();
  o.tuning.tau_d = -1.0;
  EXPECT_EQ(PidController::Create(o).status().code(), absl::StatusCode::kInvalidArgument);
  o = PidOptions();
  o.ts = 0.0;
  EXPECT_EQ(PidController::Create(o).status().code(), absl::StatusCode::kInvalidArgument);
  o = PidOptions();
  o.u_min = 2.0;
  o.u_max = 1.0;
  EXPECT_EQ(PidController::Create(o).status().code(), absl::StatusCode::kInvalidArgument);
  o = PidOptions();
  o.tuning.kc = std::nan("");
  EXPECT_EQ(PidController::Create(o).status().code(), absl::StatusCode::kInvalidArgument);
  PidController pid = Make(PidOptions());
  EXPECT_EQ(pid.Update(1.0, std::nan("")).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(pid.Update(INFINITY, 0.0).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(Pid, TuningPrintsAllParameters) {
  const PidTuning t{1.5, 20.0, 3.0, 10.0};
  EXPECT_EQ(t.ToString(), "Kc=1.5, tauI=20, tauD=3, N=10");
  EXPECT_FALSE(t.is_pi());
  EXPECT_TRUE((PidTuning{1.0, 2.0, 0.0, 10.0}).is_pi());
}

}  // namespace
}  // namespace fmpc
