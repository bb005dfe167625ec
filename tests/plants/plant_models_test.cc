// Reference answers for the three plant models (PLANTS.md §1–3, the paper's Table 2).
#include <Eigen/Eigenvalues>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "plants/column.h"
#include "plants/cstr.h"
#include "plants/jacketed_cstr.h"
#include "plants/plant.h"
#include "plants/steady_state.h"
#include "plants/wiener_hammerstein.h"

namespace fmpc {
namespace {

SteadyStateSummary SolveOrDie(const PlantModel& m, const Eigen::VectorXd& u,
                              const Eigen::VectorXd& d) {
  absl::StatusOr<SteadyStateSummary> ss = SolveSteadyState(m, u, d);
  EXPECT_TRUE(ss.ok()) << ss.status();
  EXPECT_EQ(ss->termination, SteadyStateSummary::Termination::kConverged) << ss->message;
  return *ss;
}

// PLANTS.md quotes A and R to 4 decimals (rounding error ≤ 5e-5) and T to 2 (≤ 5e-3 K):
// compare to 1e-4 and 1e-2, which the reference's digits support.
TEST(CstrPlant, SteadyStateMatchesReference) {
  CstrModel m;
  const SteadyStateSummary ss = SolveOrDie(m, m.nominal_input(), m.nominal_disturbance());
  EXPECT_NEAR(ss.x[0], 0.4949, 1e-4);
  EXPECT_NEAR(ss.x[1], 0.5051, 1e-4);
  EXPECT_NEAR(ss.x[2], 429.53, 1e-2);
  EXPECT_NEAR(ss.y[0], ss.x[1], 0.0);
  const SteadyStateSummary up =
      SolveOrDie(m, m.nominal_input(), Eigen::VectorXd::Constant(1, 1.05));
  EXPECT_NEAR(up.y[0], 0.5304, 1e-4);
}

TEST(CstrPlant, SteadyStateGainChangesSignNear436K) {
  CstrModel m;
  auto r_at = [&](double ti) {
    return SolveOrDie(m, Eigen::VectorXd::Constant(1, ti), m.nominal_disturbance()).y[0];
  };
  EXPECT_GT(r_at(431.0), r_at(430.0));  // increasing below the peak
  EXPECT_LT(r_at(442.0), r_at(441.0));  // decreasing above it
}

TEST(CstrPlant, SimulationStaysAtSteadyStateAndRespondsToDisturbance) {
  auto plant = Plant::Create(std::make_unique<CstrModel>());
  ASSERT_TRUE(plant.ok()) << plant.status();
  Plant& p = **plant;
  const Eigen::VectorXd u = p.model().nominal_input();
  ASSERT_TRUE(p.InitializeAtSteadyState(u, p.model().nominal_disturbance()).ok());
  const double r0 = p.TrueOutputs()[0];
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(p.Step(u, p.model().nominal_disturbance(), 15.0).ok());
  EXPECT_NEAR(p.TrueOutputs()[0], r0, 1e-7);
  for (int k = 0; k < 200; ++k) ASSERT_TRUE(p.Step(u, Eigen::VectorXd::Constant(1, 1.05), 15).ok());
  EXPECT_NEAR(p.TrueOutputs()[0], 0.5304, 1e-4);  // settles at the A_i = 1.05 steady state
  EXPECT_NEAR(p.time(), 220 * 15.0, 1e-9);
}

TEST(WienerHammersteinPlant, GainFallsAndTheLevelSaturatesAtTheTop) {
  WienerHammersteinModel m;
  auto level = [&](double op, double d) {
    return SolveOrDie(m, Eigen::VectorXd::Constant(1, op), Eigen::VectorXd::Constant(1, d)).y[0];
  };
  EXPECT_NEAR(level(0.0, 0.0), 0.0, 1e-9);
  EXPECT_NEAR(level(50.0, 0.0), 10.5 * std::tanh(50.0 / 55.0), 1e-6);
  // The steady-state gain falls along the valve's characteristic ...
  EXPECT_GT(level(20.0, 0.0) - level(10.0, 0.0), 4.0 * (level(90.0, 0.0) - level(80.0, 0.0)));
  // ... and with the inflow offset the transmitter pins at 10 V.
  EXPECT_EQ(level(80.0, 1.0), 10.0);
  EXPECT_EQ(level(100.0, 1.0), 10.0);
  EXPECT_LT(level(40.0, 1.0), 10.0);
}

TEST(JacketedCstr, SteadyStateMatchesReference) {
  JacketedCstrModel m;
  const SteadyStateSummary ss = SolveOrDie(m, m.nominal_input(), m.nominal_disturbance());
  EXPECT_NEAR(ss.x[0], 0.1000, 1e-4);
  EXPECT_NEAR(ss.x[1], 438.54, 1e-2);
  auto jac = StateJacobian(m, ss.x, m.nominal_input(), m.nominal_disturbance());
  ASSERT_TRUE(jac.ok());
  const Eigen::VectorXcd ev = Eigen::EigenSolver<Eigen::MatrixXd>(*jac).eigenvalues();
  for (int i = 0; i < ev.size(); ++i) {
    EXPECT_LT(ev[i].real(), 0.0) << "eigenvalue " << ev[i];
    EXPECT_NEAR(ev[i].real(), -1.34, 0.01);  // PLANTS.md: −1.34 ± 3.03i min⁻¹
    EXPECT_NEAR(std::abs(ev[i].imag()), 3.03, 0.01);
  }
}

struct Table2Row {
  int tray;
  double x, y, t_c, vapour, liquid;
};

std::vector<Table2Row> ReadTable2() {
  std::ifstream in(std::string(FMPC_SOURCE_DIR) + "/tests/data/column_table2_steady_state.csv");
  EXPECT_TRUE(in.good()) << "tests/data/column_table2_steady_state.csv missing";
  std::vector<Table2Row> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line[0] == 't') continue;
    std::stringstream ss(line);
    Table2Row r{};
    char comma = 0;
    ss >> r.tray >> comma >> r.x >> comma >> r.y >> comma >> r.t_c >> comma >> r.vapour >> comma >>
        r.liquid;
    rows.push_back(r);
  }
  return rows;
}

class ColumnPlant : public ::testing::Test {
 protected:
  void SetUp() override {
    ss_ = SolveOrDie(model_, model_.nominal_input(), model_.nominal_disturbance());
    auto prof = model_.Profile(ss_.x, model_.nominal_input(), model_.nominal_disturbance());
    ASSERT_TRUE(prof.ok()) << prof.status();
    prof_ = *prof;
  }
  ColumnModel model_;
  SteadyStateSummary ss_;
  ColumnProfile prof_;
};

// PLANTS.md §3: the full model at the Table 1 inputs against Table 2.
TEST_F(ColumnPlant, MatchesTable2) {
  const std::vector<Table2Row> table = ReadTable2();
  ASSERT_EQ(table.size(), 38u);
  double sx = 0.0, st = 0.0;
  for (const Table2Row& r : table) {
    const int n = r.tray;
    sx += std::pow(prof_.x[n] - r.x, 2);
    st += std::pow(prof_.temperature[n] - 273.15 - r.t_c, 2);
    EXPECT_NEAR(prof_.vapour[n] / r.vapour, 1.0, 0.05) << "vapour flow, tray " << n;
    EXPECT_NEAR(prof_.liquid[n] / r.liquid, 1.0, 0.05) << "liquid flow, tray " << n;
  }
  EXPECT_LE(std::sqrt(sx / 38.0), 0.03);
  EXPECT_LE(std::sqrt(st / 38.0), 1.5);
  EXPECT_GE(ss_.y[0], 0.997);
  EXPECT_LE(ss_.y[0], 0.9995);
  EXPECT_GE(ss_.y[1], 0.0003);
  EXPECT_LE(ss_.y[1], 0.002);
  EXPECT_NEAR(prof_.distillate, 13495.0, 0.05 * 13495.0);
  EXPECT_NEAR(prof_.bottoms, 31505.0, 0.05 * 31505.0);
}

TEST_F(ColumnPlant, MassBalanceCloses) {
  const double f = model_.params().feed_flow;
  const double x_f = model_.nominal_disturbance()[0];
  EXPECT_NEAR((prof_.distillate + prof_.bottoms) / f, 1.0, 1e-6);
  EXPECT_NEAR((prof_.distillate * ss_.y[0] + prof_.bottoms * ss_.y[1]) / (f * x_f), 1.0, 1e-6);
}

TEST_F(ColumnPlant, TrayResidenceTimesAreWithinChosenRange) {
  for (int n = 1; n <= ColumnParams::kTrays; ++n) {
    const double tau = prof_.holdup[n] / prof_.liquid[n];
    EXPECT_GE(tau, 0.25) << "tray " << n;
    EXPECT_LE(tau, 1.0) << "tray " << n;
  }
}

TEST_F(ColumnPlant, MoreRefluxPurifiesTheTop) {
  auto plant = Plant::Create(std::make_unique<ColumnModel>());
  ASSERT_TRUE(plant.ok());
  Plant& p = **plant;
  ASSERT_TRUE(p.SetState(ss_.x).ok());
  Eigen::VectorXd u = model_.nominal_input();
  const Eigen::VectorXd d = model_.nominal_disturbance();
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(p.Step(u, d, 1.0).ok());
  EXPECT_NEAR(p.TrueOutputs()[0], ss_.y[0], 1e-7);  // stays at its steady state
  u[0] *= 1.01;
  for (int k = 0; k < 60; ++k) ASSERT_TRUE(p.Step(u, d, 1.0).ok());
  EXPECT_GT(p.TrueOutputs()[0], ss_.y[0] + 1e-5);
  // With V fixed, more reflux means less distillate: the surplus methanol leaves at the bottom.
  EXPECT_GT(p.TrueOutputs()[1], ss_.y[1]);
}

// The banded Jacobian is an approximation for the Newton iteration only: it must not change
// the trajectory beyond the integration tolerance.
TEST_F(ColumnPlant, BandedAndDenseJacobiansGiveTheSameTrajectory) {
  PlantOptions dense;
  dense.force_dense_jacobian = true;
  auto a = Plant::Create(std::make_unique<ColumnModel>());
  auto b = Plant::Create(std::make_unique<ColumnModel>(), dense);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_TRUE((*a)->SetState(ss_.x).ok());
  ASSERT_TRUE((*b)->SetState(ss_.x).ok());
  const Eigen::VectorXd d = Eigen::VectorXd::Constant(1, 0.2);
  for (int k = 0; k < 40; ++k) {
    ASSERT_TRUE((*a)->Step(model_.nominal_input(), d, 1.0).ok());
    ASSERT_TRUE((*b)->Step(model_.nominal_input(), d, 1.0).ok());
  }
  EXPECT_LT(((*a)->TrueOutputs() - (*b)->TrueOutputs()).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_LT((*a)->TrueOutputs()[0], ss_.y[0] - 0.01);  // the top really moved
  EXPECT_GT((*a)->counters().steps, 0);
}

TEST(ColumnHydraulics, WeirFlowAndHoldupAreInverse) {
  ColumnModel m;
  for (double x : {0.001, 0.3, 0.9}) {
    for (double l : {5000.0, 14000.0, 60000.0}) {
      EXPECT_NEAR(m.WeirFlow(m.HoldupForFlow(l, x), x) / l, 1.0, 1e-9);
    }
    // Below the weir crest nothing flows.
    EXPECT_EQ(m.WeirFlow(0.5 * m.HoldupForFlow(0.0, x), x), 0.0);
  }
}

TEST(PlantInterface, RejectsBadInputs) {
  auto plant = Plant::Create(std::make_unique<CstrModel>());
  ASSERT_TRUE(plant.ok());
  Plant& p = **plant;
  const Eigen::VectorXd d = p.model().nominal_disturbance();
  EXPECT_EQ(p.Step(Eigen::VectorXd::Zero(2), d, 15.0).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(p.Step(Eigen::VectorXd::Constant(1, std::nan("")), d, 15.0).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(p.Step(p.model().nominal_input(), d, 0.0).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(p.SetState(Eigen::VectorXd::Zero(5)).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(p.SetNoise(-1.0, 1).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(p.mutable_model().SetParameter("no_such_thing", 1.0).code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(p.mutable_model().SetParameter("tau", -1.0).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Plant::Create(nullptr).status().code(), absl::StatusCode::kInvalidArgument);
  PlantOptions bad;
  bad.rtol = 0.0;
  EXPECT_EQ(Plant::Create(std::make_unique<CstrModel>(), bad).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(PlantInterface, ParametersAreSettableAndCloned) {
  CstrModel m;
  ASSERT_TRUE(m.SetParameter("tau", 90.0).ok());
  EXPECT_EQ(*m.parameter("tau"), 90.0);
  std::unique_ptr<PlantModel> c = m.Clone();
  EXPECT_EQ(*c->parameter("tau"), 90.0);
  ColumnModel col;
  ASSERT_TRUE(col.SetParameter("murphree_efficiency", 1.0).ok());
  EXPECT_EQ(*col.parameter("murphree_efficiency"), 1.0);
}

TEST(PlantInterface, NoiseIsSeededAndScaledBySpan) {
  PlantOptions o;
  o.noise_percent = 8.0;
  o.seed = 7;
  auto a = Plant::Create(std::make_unique<CstrModel>(), o);
  auto b = Plant::Create(std::make_unique<CstrModel>(), o);
  ASSERT_TRUE(a.ok() && b.ok());
  double sum2 = 0.0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const double ya = (*a)->Measure()[0];
    EXPECT_EQ(ya, (*b)->Measure()[0]);
    sum2 += std::pow(ya - (*a)->TrueOutputs()[0], 2);
  }
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.08 * 0.16, 0.08 * 0.16 * 0.05);
}

}  // namespace
}  // namespace fmpc
