// A linear time-invariant ARX predictor implementing fmpc::Predictor exactly: the linear-MPC
// baseline, and the model the NMPC tests are checked against (their optimum is known in
// closed form).
//
//   y_{k+1} = Σ_{i=0..n} A_i y_{k−i} + Σ_{j=0..m} B_j u_{k−j} + c
//
// A_i ny × ny, B_j ny × nu, c ny (an offset; zero by default). u_k is the first plan column,
// u_{k−1} … u_{k−m} come from History::u, y_k … y_{k−n} from History::y. So output_order() = n
// and input_order() = m, with History::y holding n+1 columns and History::u m columns.
//
// The Jacobian is analytic and independent of the history: block (i, j) is the Markov
// parameter G_{i−j} (zero for j > i), G_0 = B_0, G_t = Σ_{i=0..min(n,t−1)} A_i G_{t−1−i} + B_t.
//
// Thread-safety: immutable after Create; Predict may be called from several threads.
#ifndef FMPC_CORE_NMPC_LINEAR_PREDICTOR_H_
#define FMPC_CORE_NMPC_LINEAR_PREDICTOR_H_

#include <Eigen/Core>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/nmpc/predictor.h"

namespace fmpc {

class LinearPredictor final : public Predictor {
 public:
  // a: n+1 matrices ny × ny (A_0 multiplies y_k); b: m+1 matrices ny × nu (B_0 multiplies u_k);
  // offset: ny or empty (zero). Errors: INVALID_ARGUMENT for empty lists, mismatched sizes or
  // non-finite coefficients (the message names the argument and index).
  static absl::StatusOr<LinearPredictor> Create(std::vector<Eigen::MatrixXd> a,
                                                std::vector<Eigen::MatrixXd> b,
                                                Eigen::VectorXd offset = Eigen::VectorXd());

  int ny() const override { return ny_; }
  int nu() const override { return nu_; }
  int output_order() const override { return static_cast<int>(a_.size()) - 1; }
  int input_order() const override { return static_cast<int>(b_.size()) - 1; }
  bool IsSmooth() const override { return true; }

  // Errors: INVALID_ARGUMENT if history.y is not ny × (n+1), history.u not nu × m (any size
  // when m = 0), plan not nu × (≥ 1), or any value non-finite. Coverage is 1 at every step.
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override;

  // One plant step: y_{k+1} from the history and u_k (the LTI plant in tests and benches).
  Eigen::VectorXd Step(const History& history, const Eigen::VectorXd& u) const;

  // The coefficients as given to Create (offset zero-filled when it was empty).
  const std::vector<Eigen::MatrixXd>& a() const { return a_; }
  const std::vector<Eigen::MatrixXd>& b() const { return b_; }
  const Eigen::VectorXd& offset() const { return offset_; }

  // Markov parameters G_0 … G_{count−1} (ny × nu each).
  std::vector<Eigen::MatrixXd> MarkovParameters(int count) const;

 private:
  LinearPredictor() = default;

  int ny_ = 0;
  int nu_ = 0;
  std::vector<Eigen::MatrixXd> a_;
  std::vector<Eigen::MatrixXd> b_;
  Eigen::VectorXd offset_;
};

}  // namespace fmpc

#endif  // FMPC_CORE_NMPC_LINEAR_PREDICTOR_H_
