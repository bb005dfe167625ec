// Fig. 13's physical-model baseline on the 78-state column (plants/physical_model_predictor.h),
// with the settings of experiments (rtol 1e-6, sensitivities under the error test by
// forward differences): the Jacobian by the inputs route matches central differences of a much
// tighter state-only integration; the SISO subset model (x_D <- L, V held) is the full model's
// restriction; the held-tail Jacobian gives exactly the column sums fmpc::MoveProblem uses, with
// fewer CVODES steps. CPU times are printed (informational: the machine is shared).
#include <gtest/gtest.h>
#include <time.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "plants/column.h"
#include "plants/physical_model_predictor.h"

namespace fmpc {
namespace {

constexpr int kN = 10;  // N0 of the experiments

double CpuSeconds() {
  timespec t{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

PhysicalModelPredictorOptions Fig13Options() {
  PhysicalModelPredictorOptions o;
  o.sample_period = 1.0;  // min
  o.disturbance = Eigen::VectorXd::Constant(1, 0.3);
  o.rtol = 1e-6;
  o.atol_fraction = 1e-10;
  o.sensitivity_error_control = true;
  o.sensitivity_forward_differences = true;
  return o;
}

// The reference for differences: state only, rtol 1e-10.
PhysicalModelPredictorOptions ReferenceOptions() {
  PhysicalModelPredictorOptions o = Fig13Options();
  o.rtol = 1e-10;
  o.atol_fraction = 1e-13;
  o.sensitivity_error_control = false;
  return o;
}

std::unique_ptr<PhysicalModelPredictor> Make(std::unique_ptr<PlantModel> model,
                                             const PhysicalModelPredictorOptions& o) {
  absl::StatusOr<std::unique_ptr<PhysicalModelPredictor>> p =
      PhysicalModelPredictor::Create(std::move(model), o);
  EXPECT_TRUE(p.ok()) << p.status();
  return p.ok() ? std::move(*p) : nullptr;
}

std::unique_ptr<PlantModel> SisoColumn() {
  const ColumnModel column;
  absl::StatusOr<std::unique_ptr<ChannelSubsetModel>> m =
      ChannelSubsetModel::Create(std::make_unique<ColumnModel>(), {0}, {0}, column.nominal_input());
  EXPECT_TRUE(m.ok()) << m.status();
  return m.ok() ? std::move(*m) : nullptr;
}

History AtNominal(const Eigen::VectorXd& u, int ny = 1) {
  History h;
  h.y = Eigen::MatrixXd::Zero(ny, 1);
  h.u = u;
  return h;
}

// L (and V) moved in the first three samples, then held: the NMPC's plan shape with Nc = 3.
Eigen::MatrixXd HeldPlan(const Eigen::VectorXd& u0) {
  Eigen::MatrixXd plan(u0.size(), kN);
  for (int j = 0; j < kN; ++j) {
    const int k = std::min(j, 2);
    plan(0, j) = u0[0] * (1.0 + 0.004 * (k + 1) * (k % 2 == 0 ? 1.0 : -0.5));
    if (u0.size() > 1) plan(1, j) = u0[1] * (1.0 - 0.002 * (k + 1));
  }
  return plan;
}

// Central differences of `ref` w.r.t. every planned input (steps 0.05 % of the value).
Eigen::MatrixXd Differences(const PhysicalModelPredictor& ref, const History& h,
                            const Eigen::MatrixXd& plan) {
  const Eigen::Index nu = plan.rows();
  Eigen::MatrixXd fd(ref.ny() * kN, nu * kN);
  for (int l = 0; l < kN; ++l) {
    for (Eigen::Index c = 0; c < nu; ++c) {
      const double step = 5e-4 * plan(c, l);
      Eigen::MatrixXd up = plan, um = plan, yp, ym;
      up(c, l) += step;
      um(c, l) -= step;
      EXPECT_TRUE(ref.Predict(h, up, &yp, nullptr, nullptr).ok());
      EXPECT_TRUE(ref.Predict(h, um, &ym, nullptr, nullptr).ok());
      const Eigen::MatrixXd col = (yp - ym) / (2.0 * step);
      fd.col(nu * l + c) = Eigen::Map<const Eigen::VectorXd>(col.data(), col.size());
    }
  }
  return fd;
}

double RelativeError(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

TEST(PhysicalBaseline, ColumnJacobianMatchesDifferencesOfATighterIntegration) {
  const ColumnModel column;
  const History h = AtNominal(column.nominal_input(), 2);
  const Eigen::MatrixXd plan = HeldPlan(column.nominal_input());
  auto p = Make(std::make_unique<ColumnModel>(), Fig13Options());
  auto ref = Make(std::make_unique<ColumnModel>(), ReferenceOptions());
  ASSERT_TRUE(p && ref);
  ASSERT_TRUE(p->Observe(h).ok());
  ASSERT_TRUE(ref->Observe(h).ok());
  Eigen::MatrixXd pred, jac, pred_ref;
  const double t0 = CpuSeconds();
  ASSERT_TRUE(p->Predict(h, plan, &pred, &jac, nullptr).ok());
  std::printf("column (nu = 2), N0 = 10: one Jacobian prediction %.3f s CPU, %lld CVODES steps\n",
              CpuSeconds() - t0, static_cast<long long>(p->counters().jacobian_steps));
  ASSERT_TRUE(ref->Predict(h, plan, &pred_ref, nullptr, nullptr).ok());
  EXPECT_LT((pred - pred_ref).cwiseAbs().maxCoeff(), 1e-8);
  ASSERT_EQ(jac.rows(), 2 * kN);
  ASSERT_EQ(jac.cols(), 2 * kN);
  const Eigen::MatrixXd fd = Differences(*ref, h, plan);
  EXPECT_LT(RelativeError(jac, fd), 1e-3) << "jac\n" << jac << "\ndifferences\n" << fd;
  // Causality: ŷ_{k+1+i} does not depend on u_{k+j} for j > i.
  for (int i = 0; i < kN; ++i) {
    for (int j = i + 1; j < kN; ++j) {
      EXPECT_EQ(jac.block(2 * i, 2 * j, 2, 2).cwiseAbs().maxCoeff(), 0.0);
    }
  }
}

TEST(PhysicalBaseline, SisoSubsetIsTheColumnWithVHeld) {
  const ColumnModel column;
  const Eigen::VectorXd u0 = column.nominal_input();
  const Eigen::MatrixXd plan = HeldPlan(u0);
  Eigen::MatrixXd plan_full = plan;
  plan_full.row(1).setConstant(u0[1]);
  auto full = Make(std::make_unique<ColumnModel>(), Fig13Options());
  auto siso = Make(SisoColumn(), Fig13Options());
  ASSERT_TRUE(full && siso);
  ASSERT_EQ(siso->nu(), 1);
  ASSERT_EQ(siso->ny(), 1);
  ASSERT_TRUE(full->Observe(AtNominal(u0, 2)).ok());
  ASSERT_TRUE(siso->Observe(AtNominal(u0.head(1))).ok());
  EXPECT_LT((full->state() - siso->state()).cwiseAbs().maxCoeff(), 1e-9);
  Eigen::MatrixXd pf, jf, ps, js;
  ASSERT_TRUE(full->Predict(AtNominal(u0, 2), plan_full, &pf, &jf, nullptr).ok());
  ASSERT_TRUE(siso->Predict(AtNominal(u0.head(1)), plan.topRows(1), &ps, &js, nullptr).ok());
  for (int j = 0; j < kN; ++j) {
    EXPECT_NEAR(ps(0, j), pf(0, j), 1e-9) << "step " << j;
    for (int l = 0; l < kN; ++l) {
      // ∂x_D/∂L: rows 2i, columns 2l of the full Jacobian (different step sequences: rtol).
      EXPECT_NEAR(js(j, l), jf(2 * j, 2 * l), 1e-4 * jf.cwiseAbs().maxCoeff()) << j << "," << l;
    }
  }
}

TEST(PhysicalBaseline, HeldTailJacobianGivesTheColumnSumsOfTheFullOne) {
  const ColumnModel column;
  const History h = AtNominal(column.nominal_input().head(1));
  const Eigen::MatrixXd plan = HeldPlan(column.nominal_input()).topRows(1);
  PhysicalModelPredictorOptions held_options = Fig13Options();
  held_options.held_after = 3;
  auto full = Make(SisoColumn(), Fig13Options());
  auto held = Make(SisoColumn(), held_options);
  ASSERT_TRUE(full && held);
  ASSERT_TRUE(full->Observe(h).ok());
  ASSERT_TRUE(held->Observe(h).ok());
  Eigen::MatrixXd pf, jf, ph, jh;
  double t0 = CpuSeconds();
  ASSERT_TRUE(full->Predict(h, plan, &pf, &jf, nullptr).ok());
  const double cpu_full = CpuSeconds() - t0;
  t0 = CpuSeconds();
  ASSERT_TRUE(held->Predict(h, plan, &ph, &jh, nullptr).ok());
  const double cpu_held = CpuSeconds() - t0;
  const int64_t steps_full = full->counters().jacobian_steps;
  const int64_t steps_held = held->counters().jacobian_steps;
  std::printf(
      "SISO column, N0 = 10: Jacobian prediction %.3f s CPU (%lld steps) full, %.3f s "
      "(%lld steps) held after Nc = 3\n",
      cpu_full, static_cast<long long>(steps_full), cpu_held, static_cast<long long>(steps_held));
  EXPECT_LT((ph - pf).cwiseAbs().maxCoeff(), 1e-8);
  const double scale = jf.cwiseAbs().maxCoeff();
  ASSERT_GT(scale, 0.0);
  // Columns 0, 1 individually; column 2 = Σ_{j ≥ 2} (what MoveProblem sums); the rest zero.
  EXPECT_LT((jh.leftCols(2) - jf.leftCols(2)).cwiseAbs().maxCoeff(), 1e-4 * scale);
  const Eigen::VectorXd tail = jf.rightCols(kN - 2).rowwise().sum();
  EXPECT_LT((jh.col(2) - tail).cwiseAbs().maxCoeff(), 1e-4 * tail.cwiseAbs().maxCoeff());
  EXPECT_EQ(jh.rightCols(kN - 3).cwiseAbs().maxCoeff(), 0.0);
  // The sums for every Nc' ≤ 3 agree (the full and the relaxed rung).
  for (int l = 0; l < 3; ++l) {
    const Eigen::VectorXd sh = jh.rightCols(kN - l).rowwise().sum();
    const Eigen::VectorXd sf = jf.rightCols(kN - l).rowwise().sum();
    EXPECT_LT((sh - sf).cwiseAbs().maxCoeff(), 1e-4 * sf.cwiseAbs().maxCoeff()) << "l = " << l;
  }
  EXPECT_LT(steps_held, steps_full);
  // A plan that is not held gets the full Jacobian.
  Eigen::MatrixXd moving = plan;
  moving(0, kN - 1) *= 1.001;
  Eigen::MatrixXd pm, jm, pm2, jm2;
  ASSERT_TRUE(held->Predict(h, moving, &pm, &jm, nullptr).ok());
  ASSERT_TRUE(full->Predict(h, moving, &pm2, &jm2, nullptr).ok());
  EXPECT_LT((jm - jm2).cwiseAbs().maxCoeff(), 1e-12 * scale);
}

TEST(PhysicalBaseline, SubsetModelRejectsBadChannels) {
  const Eigen::VectorXd u0 = ColumnModel().nominal_input();
  EXPECT_FALSE(ChannelSubsetModel::Create(nullptr, {0}, {0}, u0).ok());
  EXPECT_FALSE(ChannelSubsetModel::Create(std::make_unique<ColumnModel>(), {}, {0}, u0).ok());
  EXPECT_FALSE(ChannelSubsetModel::Create(std::make_unique<ColumnModel>(), {2}, {0}, u0).ok());
  EXPECT_FALSE(ChannelSubsetModel::Create(std::make_unique<ColumnModel>(), {0, 0}, {0}, u0).ok());
  EXPECT_FALSE(
      ChannelSubsetModel::Create(std::make_unique<ColumnModel>(), {0}, {0}, u0.head(1)).ok());
  PhysicalModelPredictorOptions o = Fig13Options();
  o.held_after = -1;
  EXPECT_FALSE(PhysicalModelPredictor::Create(std::make_unique<ColumnModel>(), o).ok());
}

}  // namespace
}  // namespace fmpc
