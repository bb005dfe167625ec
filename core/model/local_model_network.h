// The anchored local model network: the default predictor, smooth in the plan and bounded in
// free run.
//
// One step ahead, in scaled units (core/timeseries/scaling.h),
//
//   ŷ_{k+1} = Σ_i Φ_i(z_k) β_iᵀ φ_k,   φ_k = [y_k … y_{k−n}, u_k … u_{k−m}, 1],   z_k = [y_k; u_k]
//   Φ_i(z)  = exp(−a‖z − c_i‖²) / Σ_j exp(−a‖z − c_j‖²)       (normalized Gaussian validity)
//
// a Takagi–Sugeno network of local ARX models on the operating point (the structure of Nelles'
// local model networks), iterated over the horizon with predictions fed back. Each local model
// blends two weighted least-squares fits made with the same validity weights:
//
//   β_i = (1 − λ) β_i^Δ + λ β_i^L
//   β_i^Δ  the increments fit: ŷ_{k+1} = y_k + θᵀ[Δy_k … Δy_{k−n+1}, Δu_k … Δu_{k−m+1}], no
//          constant — homogeneous like χ{S}, so its short-term accuracy survives a disturbance
//          that shifts the plant's levels;
//   β_i^L  the levels fit: the local ARX(n, m) with constant — the level anchor whose steady
//          state pulls a free-run simulation back instead of integrating every step's error.
//
// λ is the anchor. Both fits are ridge-regularized towards their global (single-model) fits,
// so that a centre with little data leans on the global model. With one centre and λ = 1 the
// network is the ARX baseline (arx.h).
//
// Why this shape: every part is C∞ in the window and the plan (no neighbour set switches), so
// the NMPC's gradients are exact everywhere and the prediction of a horizon does not depend on
// how it is split into calls (the map is a function of the window alone). Coverage is the data
// density at the operating point, Σ_i mass_i exp(−a‖z − c_i‖²) relative to the density that
// four in five training points reach, clipped to 1 — documented in docs/MODEL.md.
//
// The Jacobian is analytic (the sensitivities of the iterated map, forward in time).
//
// Thread-safety: immutable after Fit/Decode; Predict may be called from several threads.
#ifndef FMPC_CORE_MODEL_LOCAL_MODEL_NETWORK_H_
#define FMPC_CORE_MODEL_LOCAL_MODEL_NETWORK_H_

#include <Eigen/Core>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/nmpc/predictor.h"
#include "core/rules/model_spec.h"
#include "core/timeseries/time_grid.h"

namespace fmpc {

struct LocalModelNetworkOptions {
  // Number of centres (local models), in [1, kMaxCenters]; fewer when the data hold fewer
  // distinct operating points.
  int centers = 8;
  static constexpr int kMaxCenters = 64;
  // Gaussian width as a fraction of the mean distance from a centre to its nearest neighbour
  // (> 0). Smaller: more local, less smooth.
  double width = 0.5;
  // λ in [0, 1]: 0 pure increments (drifts like χ{S}), 1 pure levels (a nonlinear ARX).
  double anchor = 0.1;
  // ρ in [0, 1]: the network's one-step residual at the newest measured sample is added to the
  // next prediction and decays by ρ per step (a disturbance estimate from the window alone; 0:
  // off). With ρ > 0 the fitted regressor is one lag shorter than the window.
  double bias_carry = 0.0;
  // Ridge towards the global fit, relative to each centre's data mass (> 0).
  double ridge = 1e-4;
  // The model pipeline chooses `centers` and `anchor` by an inner validation on the fit rows
  // (model_pipeline.h); false: it uses the values above.
  bool choose_structure = true;
  // Longest plan Predict accepts, in [1, 100000].
  int max_horizon = 200;

  // INVALID_ARGUMENT naming the field ("lmn.anchor").
  absl::Status Validate() const;
};

class LocalModelNetwork final : public Predictor {
 public:
  // Segments' columns: the spec's outputs, then its inputs (engineering units).
  // FAILED_PRECONDITION when the segments hold no full window; INVALID_ARGUMENT for bad options.
  static absl::StatusOr<LocalModelNetwork> Fit(const ModelSpec& spec,
                                               std::span<const AlignedSegment> segments,
                                               const LocalModelNetworkOptions& options);

  // A versioned, checksummed encoding (core/rules/binary_io.h). Decode takes the ranges and
  // orders from the spec and refuses a blob stored for other dimensions.
  std::string Encode() const;
  static absl::StatusOr<LocalModelNetwork> Decode(std::string_view blob, const ModelSpec& spec,
                                                  int max_horizon);

  int ny() const override { return ny_; }
  int nu() const override { return nu_; }
  int output_order() const override { return n_; }
  int input_order() const override { return m_; }
  bool IsSmooth() const override { return true; }

  // Errors: INVALID_ARGUMENT for wrong sizes or non-finite values (naming the argument), or a
  // plan longer than max_horizon. extrapolated_steps counts steps with coverage below 0.2.
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override;

  int centers() const { return static_cast<int>(centers_.cols()); }
  // Coverage of the operating point z = [y; u] (scaled), in [0, 1].
  double Coverage(const Eigen::VectorXd& z_scaled) const;
  // The coverage of a trajectory over this network's data, step t from (y_{k+t}, u_{k+t}) as in
  // Predict: `prediction` (ny × N, engineering units) is any predictor's answer to `plan` from
  // `history` (sizes as Predict's, unchecked). Fills both fields of `quality`.
  void CoverageAlong(const History& history, const Eigen::MatrixXd& plan,
                     const Eigen::MatrixXd& prediction, PredictionQuality* quality) const;

 private:
  LocalModelNetwork() = default;
  static LocalModelNetwork Shell(const ModelSpec& spec, int max_horizon);
  // Φ(z) into phi (C) and, when grad is not null, ∂Φ_i/∂z into its columns (dz × C).
  void Validity(const double* z, Eigen::VectorXd* phi, Eigen::MatrixXd* grad) const;
  double Density(const double* z) const;
  // φ (scaled) of the step whose newest output is column y_col of yb and newest input column
  // u_col of ub (engineering units).
  void Regressor(const Eigen::MatrixXd& yb, const Eigen::MatrixXd& ub, Eigen::Index y_col,
                 Eigen::Index u_col, Eigen::VectorXd* phi) const;
  // The network's one-step prediction (scaled) at φ, with the operating point, the validity,
  // the local models' predictions and (grad not null) ∂Φ/∂z it used.
  Eigen::VectorXd Step(const Eigen::VectorXd& phi, Eigen::VectorXd* z, Eigen::VectorXd* valid,
                       Eigen::MatrixXd* local, Eigen::MatrixXd* grad) const;
  int regressor_dim() const { return ny_ * (fn_ + 1) + nu_ * (fm_ + 1) + 1; }

  int ny_ = 0, nu_ = 0, n_ = 0, m_ = 0;
  int fn_ = 0, fm_ = 0;  // orders of the fitted regressor (one less than n, m with a carry)
  double carry_ = 0.0;   // ρ
  int max_horizon_ = 200;
  Eigen::VectorXd y_lo_, y_span_, u_lo_, u_span_;
  Eigen::MatrixXd centers_;            // (ny + nu) × C, scaled operating points
  double a_ = 1.0;                     // 1 / (2σ²)
  std::vector<Eigen::MatrixXd> beta_;  // C of regressor_dim × ny, scaled
  Eigen::VectorXd mass_;               // C, the fraction of the training rows each centre holds
  double density_ref_ = 1.0;           // the density at least 80 % of the training rows reach
};

}  // namespace fmpc

#endif  // FMPC_CORE_MODEL_LOCAL_MODEL_NETWORK_H_
