#include "core/nmpc/linear_predictor.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "testing/nmpc_test_models.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

TEST(LinearPredictor, PredictsTheDifferenceEquation) {
  const LinearPredictor p = testing::SisoArx();
  History h;
  h.y = Eigen::RowVector2d(1.0, 2.0);  // y_{k−1}, y_k
  h.u = Eigen::MatrixXd::Constant(1, 1, 3.0);
  Eigen::MatrixXd y;
  ASSERT_TRUE(p.Predict(h, Eigen::RowVector2d(4.0, 5.0), &y, nullptr, nullptr).ok());
  const double y1 = 1.5 * 2.0 - 0.7 * 1.0 + 0.5 * 4.0 + 0.3 * 3.0;
  const double y2 = 1.5 * y1 - 0.7 * 2.0 + 0.5 * 5.0 + 0.3 * 4.0;
  EXPECT_NEAR(y(0, 0), y1, 1e-14);
  EXPECT_NEAR(y(0, 1), y2, 1e-14);
  EXPECT_NEAR(p.Step(h, Eigen::VectorXd::Constant(1, 4.0))[0], y1, 1e-14);
}

TEST(LinearPredictor, JacobianMatchesFiniteDifference) {
  const LinearPredictor p = testing::TwoByTwoArx(Eigen::Vector2d(0.1, -0.2));
  History h;
  h.y = Eigen::Vector2d(0.3, -0.1);
  h.u = Eigen::Vector2d(0.2, 0.4);
  const Eigen::MatrixXd plan = Eigen::MatrixXd::Random(2, 5);
  Eigen::MatrixXd y, jac;
  PredictionQuality q;
  ASSERT_TRUE(p.Predict(h, plan, &y, &jac, &q).ok());
  ASSERT_EQ(jac.rows(), 10);
  ASSERT_EQ(jac.cols(), 10);
  for (Eigen::Index c = 0; c < plan.size(); ++c) {
    Eigen::MatrixXd pp = plan, pm = plan, yp, ym;
    pp.data()[c] += 1e-5;
    pm.data()[c] -= 1e-5;
    ASSERT_TRUE(p.Predict(h, pp, &yp, nullptr, nullptr).ok());
    ASSERT_TRUE(p.Predict(h, pm, &ym, nullptr, nullptr).ok());
    const Eigen::MatrixXd d = (yp - ym) / 2e-5;
    for (Eigen::Index r = 0; r < d.size(); ++r) EXPECT_NEAR(jac(r, c), d.data()[r], 1e-8);
  }
  EXPECT_EQ(q.coverage, Eigen::VectorXd::Ones(5));
  EXPECT_EQ(q.extrapolated_steps, 0);
}

TEST(LinearPredictor, RejectsBadArguments) {
  const LinearPredictor p = testing::SisoArx();
  History h;
  h.y = Eigen::RowVector3d(0.0, 0.0, 0.0);  // n = 1 needs 2 columns
  h.u = Eigen::MatrixXd::Zero(1, 1);
  Eigen::MatrixXd y;
  absl::Status s = p.Predict(h, Eigen::MatrixXd::Zero(1, 2), &y, nullptr, nullptr);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("history.y"));
  h.y = Eigen::RowVector2d(0.0, 0.0);
  s = p.Predict(h, Eigen::MatrixXd::Constant(1, 2, std::nan("")), &y, nullptr, nullptr);
  EXPECT_THAT(std::string(s.message()), HasSubstr("plan"));
  EXPECT_THAT(std::string(LinearPredictor::Create({Eigen::MatrixXd::Ones(2, 2)},
                                                  {Eigen::MatrixXd::Ones(3, 1)})
                              .status()
                              .message()),
              HasSubstr("b[0]"));
}

}  // namespace
}  // namespace fmpc
