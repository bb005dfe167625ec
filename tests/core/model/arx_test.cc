#include "core/model/arx.h"

#include <random>

#include "gtest/gtest.h"
#include "testing/model_specs.h"

namespace fmpc {
namespace {

ModelSpec Spec() {
  return testing::SpecOf({{"y0", {10.0, 30.0}}, {"y1", {-5.0, 5.0}}}, {{"u0", {0.0, 100.0}}},
                         1'000'000, 1, 2);
}

// A stable 2×1 ARX(1, 2) with an offset, simulated in engineering units.
absl::StatusOr<LinearPredictor> TruePlant() {
  Eigen::MatrixXd a0(2, 2), a1(2, 2), b0(2, 1), b1(2, 1), b2(2, 1);
  a0 << 0.6, 0.1, -0.05, 0.7;
  a1 << 0.1, 0.0, 0.02, -0.1;
  b0 << 0.02, -0.01;
  b1 << 0.05, 0.02;
  b2 << 0.01, 0.0;
  Eigen::VectorXd c(2);
  c << 4.0, -0.3;
  return LinearPredictor::Create({a0, a1}, {b0, b1, b2}, c);
}

AlignedSegment Simulate(const LinearPredictor& plant, int rows, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> level(0.0, 100.0);
  AlignedSegment seg{0, 1'000'000, Eigen::MatrixXd::Zero(rows, 3)};
  seg.values.row(0) << 20.0, 0.0, 50.0;
  seg.values.row(1) << 20.0, 0.0, 50.0;
  seg.values.row(2) << 20.0, 0.0, 50.0;
  for (int k = 0; k < rows; ++k) {
    if (k >= 3) seg.values(k, 2) = level(rng);
  }
  for (int k = 2; k + 1 < rows; ++k) {
    History h;
    h.y = seg.values.block(k - 1, 0, 2, 2).transpose();
    h.u = seg.values.block(k - 2, 2, 2, 1).transpose();
    const Eigen::VectorXd u = seg.values.row(k).tail(1).transpose();
    seg.values.row(k + 1).head(2) = plant.Step(h, u).transpose();
  }
  return seg;
}

TEST(Arx, RecoversTheCoefficientsOfAnArxPlant) {
  absl::StatusOr<LinearPredictor> plant = TruePlant();
  ASSERT_TRUE(plant.ok());
  const AlignedSegment seg = Simulate(*plant, 600, 1);
  absl::StatusOr<LinearPredictor> fit = FitArx(Spec(), {&seg, 1});
  ASSERT_TRUE(fit.ok()) << fit.status();
  for (int i = 0; i < 2; ++i) EXPECT_LT((fit->a()[i] - plant->a()[i]).norm(), 1e-6) << i;
  for (int j = 0; j < 3; ++j) EXPECT_LT((fit->b()[j] - plant->b()[j]).norm(), 1e-6) << j;
  EXPECT_LT((fit->offset() - plant->offset()).norm(), 1e-5);
}

TEST(Arx, EncodingRoundTripsBitExactAndChecksTheOrders) {
  absl::StatusOr<LinearPredictor> plant = TruePlant();
  ASSERT_TRUE(plant.ok());
  const AlignedSegment seg = Simulate(*plant, 300, 2);
  absl::StatusOr<LinearPredictor> fit = FitArx(Spec(), {&seg, 1});
  ASSERT_TRUE(fit.ok());
  const std::string blob = EncodeArx(*fit);
  absl::StatusOr<LinearPredictor> back = DecodeArx(blob, Spec());
  ASSERT_TRUE(back.ok()) << back.status();
  for (int i = 0; i < 2; ++i) EXPECT_EQ(back->a()[i], fit->a()[i]);
  for (int j = 0; j < 3; ++j) EXPECT_EQ(back->b()[j], fit->b()[j]);
  EXPECT_EQ(back->offset(), fit->offset());
  ModelSpec other = Spec();
  other.output_order = 2;
  EXPECT_TRUE(absl::IsInvalidArgument(DecodeArx(blob, other).status()));
  std::string corrupt = blob;
  corrupt[20] ^= 1;
  EXPECT_TRUE(absl::IsDataLoss(DecodeArx(corrupt, Spec()).status()));
}

TEST(Arx, NoFullWindowIsFailedPrecondition) {
  AlignedSegment seg{0, 1'000'000, Eigen::MatrixXd::Zero(3, 3)};
  EXPECT_TRUE(absl::IsFailedPrecondition(FitArx(Spec(), {&seg, 1}).status()));
}

}  // namespace
}  // namespace fmpc
