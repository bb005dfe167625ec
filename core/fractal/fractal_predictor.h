// Prediction with the fractal rule set: ŷ_{k+1} = χ{S} (eq. 14, Fig. 3; docs/DESIGN.md §4).
//
// For the current window — h_q = [Δy_k … Δy_{k−n+1}], c_q = [Δu_k … Δu_{k−m+1}], scaled — the
// known part is q = h_q (outputs mode) or q = [h_q | c_q] (joint mode). For every candidate
// representative s with known part k_s:
//   M_s = ⟨q, k_s⟩ / ⟨k_s, k_s⟩                       (least-squares scale of q onto s)
//   ρ_s = ‖q − M_s k_s‖ / max(‖q‖, η)                  (= sin of the angle between q and k_s)
//   μ_s = trapezoid(ρ_s; core, support)                1 up to core (default ε), 0 from support
//         outputs mode: min'd with the control-pattern membership of c_q against c_s
//         (per element 1 up to quantum/2, 0 from quantum);
//         with an input-level context: times the kernel (1 − d²/w²)², d = ‖u_k − u_s‖.
// Variants (ChiVariant):
//   kAverage      ô = Σ μ_s M_s o_s / Σ μ_s (the paper's eq. 9 over scaled consequents);
//   kLocalLinear  ô = θᵀ q with θ the weighted least-squares fit o_s/‖k_s‖ ≈ θᵀ k_s/‖k_s‖ over
//                 the K best-matching representatives (weights (1 − ρ²/b²)², b the (K+1)-th
//                 residual, times the context kernel), ridge-regularized: the same rules used
//                 as local data. Homogeneous, so disturbance invariance is kept. With
//                 `bandwidth` b the weights are (1 − ρ²/b²)² over every representative within b
//                 instead (smooth, see ChiOptions::bandwidth).
//   kScheduledLinear  ô = θ(ū_k)ᵀ q: the kLocalLinear fit over every representative, weighted by
//                 the input-level context kernel only (no direction weighting), so θ depends on
//                 the context level ū_k alone. For nu = 1 it is precomputed on a grid of
//                 kScheduleGrid levels and interpolated linearly (continuous in ū, exact
//                 Jacobian of the interpolant); for nu > 1 it is solved per step. The fastest
//                 variant and, on the CSTR, as accurate as kLocalLinear (docs/MODEL.md).
// Then ŷ_{k+1} = y_k + ô. Multi-step prediction shifts the window, feeding back predictions and
// the planned inputs. A quiescent query (‖h_q‖ and in joint mode ‖c_q‖ below η) uses the
// quiescent representatives (unscaled, distance core..support × η); if none matches, ô = 0 (a
// homogeneous model is exact at rest). When nothing fires, the best-matching representative's
// M_s o_s is used and the step is marked extrapolated (coverage 0).
//
// Smoothness: memberships are piecewise linear and the candidate set changes with q, so ŷ is
// continuous and piecewise smooth in the plan; the Jacobian is exact where it is smooth.
// kLocalLinear with a fixed bandwidth is continuously differentiable (ChiOptions::bandwidth).
// Scalar types: the templates are instantiated for double, Jet<> and SmallJet (jet.h).
//
// Thread-safety: FractalChi and FractalRulePredictor are immutable after Create; Predict is
// const and may be called from several threads at once.
#ifndef FMPC_CORE_FRACTAL_FRACTAL_PREDICTOR_H_
#define FMPC_CORE_FRACTAL_FRACTAL_PREDICTOR_H_

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/fractal/fractal_rule_set.h"
#include "core/fractal/internal/direction_tree.h"
#include "core/nmpc/predictor.h"
#include "core/timeseries/scaling.h"

namespace fmpc {

enum class ChiVariant { kAverage = 0, kLocalLinear = 1, kScheduledLinear = 2 };

struct ChiOptions {
  ChiVariant variant = ChiVariant::kAverage;
  // Residual ρ at which a representative's membership starts to fall (0: the set's ε) and at
  // which it reaches 0 (0: 3 × core). Need 0 < core < support < 1 after defaults.
  double core = 0.0;
  double support = 0.0;
  // kLocalLinear: representatives used as local data (0: 4·p + 4, p the known dimension).
  // Fewer than p + 1 candidates fall back to kAverage for that step.
  int neighbors = 0;
  // kLocalLinear: > 0, a fixed residual bandwidth b in (0, 1) instead of the neighbours' rank:
  // every admissible representative with ρ < b is local data, weighted (1 − ρ²/b²)², and the
  // ridge leans on θ0 with at least one full weight, so χ is continuously differentiable in the
  // window and the plan (no neighbour set that switches; with none inside b, θ = θ0) except at
  // the quiescent threshold η of a window at rest. 0: the nearest `neighbors`. Exclusive with
  // `neighbors`.
  double bandwidth = 0.0;
  // kLocalLinear, kScheduledLinear: Tikhonov term ridge · Σw · ‖θ − θ0‖² with θ0 the global
  // least-squares fit over all representatives (so a sparse neighbourhood leans on the global
  // incremental model). Must be > 0.
  double ridge = 1e-3;
  // > 0: input-level context kernel half-width w on ‖ū_k − ū_s‖ (scaled units). 0: off.
  double context_width = 0.0;
  // The context level ū_k = Σ_j λ^j u_{k−j} / Σ_j λ^j over j = 0 … m (λ = context_filter in
  // [0, 1]); u_{k−j} is recovered from u_k and the increments c, for rules and queries alike.
  // λ = 0 uses u_k alone; λ > 0 approximates the lagged state the input has driven (for the
  // CSTR, the reactor temperature that lags the inlet temperature).
  double context_filter = 0.0;
  // kLocalLinear, kScheduledLinear: standard deviation σ of the noise on each measured output
  // increment (scaled units; √2 × the output noise). The fit then minimizes the expected error
  // for noisy regressors, Σ w (t − θᵀz)² + Σ w σ²/‖k_s‖² ‖θ_h‖², which keeps θ_h from
  // amplifying the noise of a measured window (with σ = 0 a model fitted on clean data is very
  // sensitive to noisy windows: docs/MODEL.md). Must be >= 0.
  double increment_noise = 0.0;
  // Longest plan Predict accepts.
  int max_horizon = 200;

  // INVALID_ARGUMENT naming the field.
  absl::Status Validate() const;
};

// Per predicted step.
struct ChiStepInfo {
  double coverage = 0.0;  // min(1, Σ μ_s), 1 for a quiescent query answered by homogeneity
  bool extrapolated = false;
};

// χ{S} on scaled values. Holds the representatives in the layout the search wants (unit
// directions of the known parts, consequents, context levels).
class FractalChi {
 public:
  static constexpr int kScheduleGrid = 512;
  // Errors: INVALID_ARGUMENT for invalid options or an inconsistent set, FAILED_PRECONDITION for
  // a set without any non-quiescent representative.
  static absl::StatusOr<FractalChi> Create(FractalRuleSet set, const ChiOptions& options);

  const FractalRuleSet& set() const { return set_; }
  const ChiOptions& options() const { return options_; }  // with defaults resolved
  const IncrementalLayout& layout() const { return set_.layout; }
  int known_dim() const { return p_; }

  // One step: h (ny·n), c (nu·m), u_level (nu) → o = Δy_{k+1} (ny). Scaled units.
  template <typename T>
  ChiStepInfo Increment(const T* h, const T* c, const T* u_level, T* o) const;

  // Multi-step prediction, scaled units, column-major arrays:
  //   y_hist ny × (n+1) (y_{k−n} … y_k), u_hist nu × m (u_{k−m} … u_{k−1}),
  //   plan nu × steps (u_k … u_{k+steps−1}), out ny × steps (ŷ_{k+1} …), info `steps` entries
  //   (may be null). Sizes are the caller's responsibility (asserted).
  template <typename T>
  void Predict(const T* y_hist, const T* u_hist, const T* plan, int steps, T* out,
               ChiStepInfo* info) const;

 private:
  FractalChi() = default;
  // Create's steps, in order (each needs the ones before).
  absl::Status GatherRepresentatives();
  void FitPrior();
  void BuildIndex();
  void SortByLevel();
  void BuildSchedule();
  template <typename T>
  void ContextLevel(const T* u_level, const T* c, T* out) const;
  template <typename T>
  ChiStepInfo Quiescent(const T* q, const T* c, const T* u_level, T* o) const;
  template <typename T>
  ChiStepInfo Scheduled(const T* q, const T* u_level, T* o) const;
  // θ(level) by the weighted fit over every representative (double), and its kernel mass.
  void FitAtLevel(const double* level, double* theta, double* mass) const;
  template <typename T>
  ChiStepInfo LocalLinear(const T* q, const T* c, const T* u_level, const T& nq2,
                          const double* qhat, T* o) const;
  template <typename T>
  ChiStepInfo Average(const T* q, const T* c, const T* u_level, const T& nq2, const double* qhat,
                      T* o) const;
  template <typename T>
  ChiStepInfo Nearest(const T* q, const T* c, const T* u_level, const double* qhat, T* o) const;
  // kLocalLinear's neighbourhood: of the representatives admissible at input level `uv` and
  // control pattern `cv` (values), the K + 1 of smallest residual 1 − cos² to qhat, ascending
  // (ties by index), in `ranked`; returns how many were admissible.
  size_t RankNeighbours(const double* uv, const double* cv, const double* qhat,
                        std::vector<std::pair<double, Eigen::Index>>* ranked) const;
  // cos θ_s = ⟨q̂, k̂_s⟩ of representative s.
  double Cosine(const double* qhat, Eigen::Index s) const;
  // Sets `ids` to every representative whose direction (or, unless positive_scale_only, its
  // opposite) lies within chord distance √radius_sq of the unit vector qhat — a superset of
  // those with sin θ below the matching bound — in ascending order; every representative if
  // radius_sq ≥ 1 (then the two half-sphere queries would overlap). With a context kernel,
  // `level` (nu values) further restricts them to the box |u_s − level|_∞ < width that holds
  // every representative the kernel admits.
  // cos2 gets, per id, the float ⟨q̂, k̂_s⟩² the cap scan computed (error < 1e-5), or NaN.
  void Candidates(const double* qhat, double radius_sq, const double* level,
                  std::vector<uint32_t>* ids, std::vector<float>* cos2) const;
  // The cap scan behind Candidates (see scan_unit_): appends, unordered, every member with
  // float ⟨q, k̂_s⟩² ≥ min_cos2 of the groups that can hold one.
  void BuildCaps();
  void ScanCaps(const float* q, float min_cos2, std::vector<uint32_t>* ids,
                std::vector<float>* cos2) const;
  // Float ⟨q, k̂_s⟩² of every representative s (error < 1e-5), by representative.
  void AllCos2(const float* q, float* cos2_by_rep) const;
  template <int kP>
  void ScanCapsFixed(const float* q, float min_cos2, std::vector<uint32_t>* ids,
                     std::vector<float>* cos2) const;

  FractalRuleSet set_;
  ChiOptions options_;
  int p_ = 0;             // known dimension
  bool outputs_ = false;  // outputs mode
  double eta_ = 0.0;
  // Non-quiescent representatives (columns).
  Eigen::MatrixXd known_;  // p × A, k_s
  Eigen::MatrixXd unit_;   // p × A, k_s / ‖k_s‖
  Eigen::VectorXd norm2_;  // A, ‖k_s‖²
  Eigen::MatrixXd out_;    // ny × A, o_s
  Eigen::MatrixXd ctrl_;   // nu·m × A, c_s (outputs mode)
  Eigen::MatrixXd level_;  // nu × A, u_s
  Eigen::MatrixXd prior_;  // p × ny, θ0: global fit, the ridge target of kLocalLinear
  // kScheduledLinear (nu = 1): θ at grid levels lo + g·step, p·ny per level (column-major θ),
  // and the context kernel mass Σκ there (coverage).
  double grid_lo_ = 0.0, grid_step_ = 1.0;
  std::vector<double> grid_theta_, grid_mass_;
  double level_lo_ = 0.0, level_hi_ = 0.0;  // range of the representatives' context levels
  // Quiescent representatives.
  Eigen::MatrixXd q_known_, q_out_, q_ctrl_, q_level_;
  // Index over the unit directions k̂_s, folded onto k̂_0 ≥ 0 unless positive_scale_only (then
  // only k̂_s itself is similar to q̂): the candidate search of kAverage and kLocalLinear.
  // With a context kernel the index points are [k̂_s | ū_s], so that the kernel's box prunes too.
  internal::DirectionTree<double> index_;
  bool fold_ = false;
  // Small sets (at most kScanMax representatives, p ≤ kScanMaxDim): the candidate search is a
  // one-level cap tree on lines (directions up to sign) instead: the index's leaves are groups,
  // each with a centre line c_g and the cosine bound below which no member can be within the
  // support of q̂ (triangle inequality of the angle between lines); the surviving groups'
  // members are scanned as float cosines, four at a time. Fewer operations than the tree's node
  // tests and leaf scans at |S| ≈ 500. Float data, dimension-major, zero-padded to multiples of
  // four: members in index slot order (each group starting at a multiple of four), centres.
  static constexpr int kScanMax = 4096;
  static constexpr int kScanMaxDim = 64;  // = FractalChiScanMaxDim() in the .cc
  std::vector<float> scan_unit_;          // p × scan_stride_
  std::vector<uint32_t> scan_id_;         // scan_stride_: representative, or UINT32_MAX (pad)
  size_t scan_stride_ = 0;
  std::vector<float> cap_centre_;    // p × cap_stride_
  std::vector<float> cap_min_cos2_;  // cap_stride_: visit if ⟨q̂, c_g⟩² ≥ it (pads: 4)
  std::vector<uint32_t> cap_begin_;  // groups + 1: member range [begin, next begin)
  size_t cap_stride_ = 0;
  double cap_chord_sq_ = -1.0;  // the candidate radius the bounds were made for

  // Context on one input (kLocalLinear's scan): representatives sorted by level, their levels
  // and unit directions in that order.
  std::vector<uint32_t> by_level_;
  std::vector<double> sorted_level_;
  Eigen::MatrixXd sorted_unit_;
  // Chord radius² on the unit sphere that contains every representative with sin θ < support.
  double support_chord_sq_ = 0.0;
};

// χ{S} behind the NMPC's Predictor interface (core/nmpc/predictor.h): engineering units in and
// out, scaled internally by the tags' ranges (scaled = (v − lo)/(hi − lo)); the Jacobian comes
// from running χ on jets.
class FractalRulePredictor : public Predictor {
 public:
  // INVALID_ARGUMENT unless there are ny output and nu input ranges, each finite with hi > lo,
  // or when χ's options are invalid.
  static absl::StatusOr<std::unique_ptr<FractalRulePredictor>> Create(
      FractalRuleSet set, std::vector<EngineeringRange> output_ranges,
      std::vector<EngineeringRange> input_ranges, const ChiOptions& options);

  int ny() const override { return chi_.layout().ny; }
  int nu() const override { return chi_.layout().nu; }
  int output_order() const override { return chi_.layout().n; }
  int input_order() const override { return chi_.layout().m; }

  // Errors: INVALID_ARGUMENT for history.y not ny × (n+1), history.u not nu × m, plan not
  // nu × N with 1 ≤ N ≤ max_horizon, or NaN/Inf anywhere (the message names the argument).
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override;
  // Dual numbers seeded with the directions (see Predictor::PredictAlong).
  absl::Status PredictAlong(const History& history, const Eigen::MatrixXd& plan,
                            const Eigen::MatrixXd& directions, Eigen::MatrixXd* prediction,
                            Eigen::MatrixXd* sensitivity,
                            PredictionQuality* quality) const override;

  // The local-linear χ with a fixed bandwidth is continuously differentiable (ChiOptions::
  // bandwidth); every other variant switches neighbours or memberships.
  bool IsSmooth() const override {
    return chi_.options().variant == ChiVariant::kLocalLinear && chi_.options().bandwidth > 0.0;
  }

  const FractalChi& chi() const { return chi_; }

 private:
  // Predict and PredictAlong: the derivative along `directions` (null: prediction only).
  absl::Status Evaluate(const History& history, const Eigen::MatrixXd& plan,
                        const Eigen::MatrixXd* directions, Eigen::MatrixXd* prediction,
                        Eigen::MatrixXd* derivative, PredictionQuality* quality) const;
  FractalRulePredictor(FractalChi chi, std::vector<EngineeringRange> output_ranges,
                       std::vector<EngineeringRange> input_ranges)
      : chi_(std::move(chi)),
        output_ranges_(std::move(output_ranges)),
        input_ranges_(std::move(input_ranges)) {}
  FractalChi chi_;
  std::vector<EngineeringRange> output_ranges_;  // ny
  std::vector<EngineeringRange> input_ranges_;   // nu
};

}  // namespace fmpc

#endif  // FMPC_CORE_FRACTAL_FRACTAL_PREDICTOR_H_
