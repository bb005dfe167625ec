#include "core/pid/fopdt.h"

#include <cmath>

#include "gtest/gtest.h"

namespace fmpc {
namespace {

// The exact step response of k e^{−θs}/(τs+1) to a step du at t_step.
void FopdtResponse(double k, double tau, double theta, double du, double t_step, double y0, int n,
                   double dt, Eigen::VectorXd* t, Eigen::VectorXd* y) {
  t->resize(n);
  y->resize(n);
  for (int i = 0; i < n; ++i) {
    (*t)[i] = i * dt;
    const double s = (*t)[i] - t_step - theta;
    (*y)[i] = y0 + (s > 0.0 ? k * du * (1.0 - std::exp(-s / tau)) : 0.0);
  }
}

TEST(Fopdt, IdentifiesAnExactFopdtResponse) {
  Eigen::VectorXd t, y;
  FopdtResponse(-2.0, 10.0, 3.0, 0.5, 5.0, 7.0, 2001, 0.1, &t, &y);
  absl::StatusOr<FopdtFitSummary> fit = IdentifyFopdt(t, y, 5.0, 7.0, 0.5);
  ASSERT_TRUE(fit.ok()) << fit.status();
  ASSERT_EQ(fit->termination, FopdtFitSummary::Termination::kConverged) << fit->message;
  EXPECT_NEAR(fit->fopdt.gain, -2.0, 2e-4);  // the record ends at 16 τ: e^{−16} is negligible
  EXPECT_NEAR(fit->fopdt.tau, 10.0, 0.02);
  EXPECT_NEAR(fit->fopdt.theta, 3.0, 0.02);
  EXPECT_LT(fit->rms_error, 1e-3);
}

TEST(Fopdt, FlatResponseIsNoResponse) {
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(50, 0.0, 49.0);
  Eigen::VectorXd y = Eigen::VectorXd::Constant(50, 1.0);
  absl::StatusOr<FopdtFitSummary> fit = IdentifyFopdt(t, y, 0.0, 1.0, 1.0);
  ASSERT_TRUE(fit.ok());
  EXPECT_EQ(fit->termination, FopdtFitSummary::Termination::kNoResponse);
}

TEST(Fopdt, RejectsBadInputs) {
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(10, 0.0, 9.0);
  Eigen::VectorXd y = Eigen::VectorXd::Zero(10);
  EXPECT_EQ(IdentifyFopdt(t, Eigen::VectorXd::Zero(9), 0, 0, 1).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(IdentifyFopdt(t, y, 0, 0, 0.0).status().code(), absl::StatusCode::kInvalidArgument);
  Eigen::VectorXd bad = y;
  bad[3] = std::nan("");
  EXPECT_EQ(IdentifyFopdt(t, bad, 0, 0, 1).status().code(), absl::StatusCode::kInvalidArgument);
  Eigen::VectorXd back = t;
  back[4] = back[3];
  EXPECT_EQ(IdentifyFopdt(back, y, 0, 0, 1).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(Simc, PiRulesMatchTheFormulas) {
  SimcOptions o;
  o.tau_c = 1.0;
  absl::StatusOr<PidTuning> t = SimcTuning({2.0, 10.0, 1.0}, o);
  ASSERT_TRUE(t.ok());
  EXPECT_DOUBLE_EQ(t->kc, 10.0 / (2.0 * 2.0));
  EXPECT_DOUBLE_EQ(t->tau_i, 8.0);  // min(τ, 4(τc + θ))
  EXPECT_EQ(t->tau_d, 0.0);
  // Lag-dominant: τI = τ.
  t = SimcTuning({2.0, 5.0, 1.0}, o);
  EXPECT_DOUBLE_EQ(t->tau_i, 5.0);
}

TEST(Simc, PidIsTheSeriesFormWithADelayThirdDerivative) {
  SimcOptions o;
  o.type = SimcOptions::Type::kPid;
  o.ts = 0.5;  // θ_eff = 1.5 → τc = 1.5
  absl::StatusOr<PidTuning> t = SimcTuning({-1.0, 20.0, 1.25}, o);
  ASSERT_TRUE(t.ok());
  const double theta = 1.5, kc = 20.0 / (-1.0 * 3.0), ti = 12.0, td = theta / 3.0;
  EXPECT_NEAR(t->kc, kc * (1.0 + td / ti), 1e-12);
  EXPECT_NEAR(t->tau_i, ti + td, 1e-12);
  EXPECT_NEAR(t->tau_d, ti * td / (ti + td), 1e-12);
  EXPECT_LT(t->kc, 0.0);  // negative plant gain → reverse action
}

TEST(Simc, RejectsUnusableModels) {
  EXPECT_FALSE(SimcTuning({0.0, 1.0, 1.0}, {}).ok());
  EXPECT_FALSE(SimcTuning({1.0, 0.0, 1.0}, {}).ok());
  EXPECT_FALSE(SimcTuning({1.0, 1.0, -1.0}, {}).ok());
  EXPECT_FALSE(SimcTuning({1.0, 1.0, 0.0}, {}).ok());  // no delay, no τc: infinite gain
}

}  // namespace
}  // namespace fmpc
