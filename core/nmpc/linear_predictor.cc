#include "core/nmpc/linear_predictor.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace fmpc {

absl::StatusOr<LinearPredictor> LinearPredictor::Create(std::vector<Eigen::MatrixXd> a,
                                                        std::vector<Eigen::MatrixXd> b,
                                                        Eigen::VectorXd offset) {
  if (a.empty()) return absl::InvalidArgumentError("a: must hold at least A_0");
  if (b.empty()) return absl::InvalidArgumentError("b: must hold at least B_0");
  const Eigen::Index ny = a[0].rows();
  const Eigen::Index nu = b[0].cols();
  if (ny < 1) return absl::InvalidArgumentError("a[0]: must have >= 1 row (ny)");
  if (nu < 1) return absl::InvalidArgumentError("b[0]: must have >= 1 column (nu)");
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].rows() != ny || a[i].cols() != ny || !a[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("a[", i, "]: must be finite ", ny, " x ", ny,
                                                     ", got ", a[i].rows(), " x ", a[i].cols()));
    }
  }
  for (size_t j = 0; j < b.size(); ++j) {
    if (b[j].rows() != ny || b[j].cols() != nu || !b[j].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("b[", j, "]: must be finite ", ny, " x ", nu,
                                                     ", got ", b[j].rows(), " x ", b[j].cols()));
    }
  }
  if (offset.size() == 0) offset = Eigen::VectorXd::Zero(ny);
  if (offset.size() != ny || !offset.allFinite()) {
    return absl::InvalidArgumentError(
        absl::StrCat("offset: must be finite with ", ny, " elements, got ", offset.size()));
  }
  LinearPredictor p;
  p.ny_ = static_cast<int>(ny);
  p.nu_ = static_cast<int>(nu);
  p.a_ = std::move(a);
  p.b_ = std::move(b);
  p.offset_ = std::move(offset);
  return p;
}

std::vector<Eigen::MatrixXd> LinearPredictor::MarkovParameters(int count) const {
  std::vector<Eigen::MatrixXd> g;
  g.reserve(count);
  for (int t = 0; t < count; ++t) {
    Eigen::MatrixXd gt = t < static_cast<int>(b_.size()) ? b_[t] : Eigen::MatrixXd::Zero(ny_, nu_);
    for (int i = 0; i < static_cast<int>(a_.size()) && i <= t - 1; ++i) gt += a_[i] * g[t - 1 - i];
    g.push_back(std::move(gt));
  }
  return g;
}

Eigen::VectorXd LinearPredictor::Step(const History& history, const Eigen::VectorXd& u) const {
  const Eigen::Index ny1 = history.y.cols();
  const Eigen::Index m = history.u.cols();
  Eigen::VectorXd y = offset_ + b_[0] * u;
  for (size_t i = 0; i < a_.size(); ++i) y += a_[i] * history.y.col(ny1 - 1 - i);
  for (size_t j = 1; j < b_.size(); ++j) y += b_[j] * history.u.col(m - j);
  return y;
}

absl::Status LinearPredictor::Predict(const History& history, const Eigen::MatrixXd& plan,
                                      Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                                      PredictionQuality* quality) const {
  const int n = output_order();
  const int m = input_order();
  FMPC_RETURN_IF_ERROR(CheckPredictorArguments(*this, history, plan));
  const int steps = static_cast<int>(plan.cols());

  // A rolling window [y_{k−n} … y_k | predicted] and [u_{k−m} … u_{k−1} | plan].
  Eigen::MatrixXd y(ny_, n + 1 + steps);
  y.leftCols(n + 1) = history.y;
  Eigen::MatrixXd u(nu_, m + steps);
  if (m > 0) u.leftCols(m) = history.u;
  u.rightCols(steps) = plan;
  for (int t = 0; t < steps; ++t) {
    Eigen::VectorXd next = offset_;
    for (int i = 0; i <= n; ++i) next += a_[i] * y.col(n + t - i);
    for (int j = 0; j <= m; ++j) next += b_[j] * u.col(m + t - j);
    y.col(n + 1 + t) = next;
  }
  if (prediction != nullptr) *prediction = y.rightCols(steps);
  if (jacobian != nullptr) {
    const std::vector<Eigen::MatrixXd> g = MarkovParameters(steps);
    jacobian->setZero(Eigen::Index{ny_} * steps, Eigen::Index{nu_} * steps);
    for (int i = 0; i < steps; ++i) {
      for (int j = 0; j <= i; ++j)
        jacobian->block(Eigen::Index{ny_} * i, Eigen::Index{nu_} * j, ny_, nu_) = g[i - j];
    }
  }
  if (quality != nullptr) {
    quality->coverage = Eigen::VectorXd::Ones(steps);
    quality->extrapolated_steps = 0;
  }
  return absl::OkStatus();
}

}  // namespace fmpc
