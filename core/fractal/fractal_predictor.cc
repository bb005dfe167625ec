#include "core/fractal/fractal_predictor.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <numeric>
#include <span>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/autodiff/jet.h"
#include "core/base/status_macros.h"
#include "core/fractal/internal/float4.h"

namespace fmpc {
namespace {

constexpr int FractalChiScanMaxDim() { return 64; }

// Trapezoid: 1 up to core, linear to 0 at support.
template <typename T>
T Trapezoid(const T& r, double core, double support) {
  if (r <= core) return T(1.0);
  if (r >= support) return T(0.0);
  return (support - r) / (support - core);
}

// Context kernel (1 − d²/w²)² on the input level; smooth, zero beyond w.
template <typename T>
T ContextKernel(const T* u, const double* us, int nu, double width) {
  if (width <= 0.0) return T(1.0);
  T d2(0.0);
  for (int i = 0; i < nu; ++i) {
    const T d = u[i] - us[i];
    d2 += d * d;
  }
  const double w2 = width * width;
  if (!(d2 < w2)) return T(0.0);
  const T a = 1.0 - d2 / w2;
  return a * a;
}

// Control-pattern membership (outputs mode): per element 1 up to quantum/2, 0 from quantum, min.
template <typename T>
T ControlMembership(const T* c, const double* cs, int size, double quantum) {
  using std::abs;
  T mu(1.0);
  for (int i = 0; i < size; ++i) {
    const T e = abs(c[i] - cs[i]);
    const T mi = Trapezoid(e, 0.5 * quantum, quantum);
    if (mi < mu) mu = mi;
    if (!(mu > 0.0)) break;
  }
  return mu;
}

// Solves A x = b in place for small symmetric positive definite A (dim × dim, row-major) with
// `rhs` right-hand sides (b dim × rhs, row-major). Returns false if A is not positive definite.
template <typename T>
bool CholeskySolve(std::vector<T>& a, std::vector<T>& b, int dim, int rhs) {
  using std::sqrt;
  for (int j = 0; j < dim; ++j) {
    T d = a[static_cast<size_t>(j) * dim + j];
    for (int k = 0; k < j; ++k)
      d -= a[static_cast<size_t>(j) * dim + k] * a[static_cast<size_t>(j) * dim + k];
    if (!(d > 0.0)) return false;
    const T l = sqrt(d);
    a[static_cast<size_t>(j) * dim + j] = l;
    for (int i = j + 1; i < dim; ++i) {
      T s = a[static_cast<size_t>(i) * dim + j];
      for (int k = 0; k < j; ++k)
        s -= a[static_cast<size_t>(i) * dim + k] * a[static_cast<size_t>(j) * dim + k];
      a[static_cast<size_t>(i) * dim + j] = s / l;
    }
  }
  for (int r = 0; r < rhs; ++r) {
    for (int i = 0; i < dim; ++i) {  // forward: L y = b
      T s = b[static_cast<size_t>(i) * rhs + r];
      for (int k = 0; k < i; ++k)
        s -= a[static_cast<size_t>(i) * dim + k] * b[static_cast<size_t>(k) * rhs + r];
      b[static_cast<size_t>(i) * rhs + r] = s / a[static_cast<size_t>(i) * dim + i];
    }
    for (int i = dim - 1; i >= 0; --i) {  // backward: Lᵀ x = y
      T s = b[static_cast<size_t>(i) * rhs + r];
      for (int k = i + 1; k < dim; ++k)
        s -= a[static_cast<size_t>(k) * dim + i] * b[static_cast<size_t>(k) * rhs + r];
      b[static_cast<size_t>(i) * rhs + r] = s / a[static_cast<size_t>(i) * dim + i];
    }
  }
  return true;
}

// Per-thread buffers of χ, so that a prediction does not allocate once they have grown
// (Predict is const and may run on several threads at once).
struct CandidateScratch {
  std::vector<uint32_t> ids;
  std::vector<float> cos2;  // float ⟨q̂, k̂_s⟩² of ids (cap scan), NaN where unknown
  std::vector<std::pair<double, Eigen::Index>> ranked;
  std::vector<double> cosines;
};
CandidateScratch& Scratch() {
  thread_local CandidateScratch scratch;
  return scratch;
}
// The values of x[0, n) (the Jets' value parts), in `small` when they fit (kSmall entries),
// else in `heap`.
// A margin far above the float cap scan's error on cos² (< 1e-5): beyond it the float value
// decides a comparison, within it the exact cosine is computed.
constexpr double kDecide = 1e-4;

template <typename T, size_t kSmall>
const double* ValuesOf(const T* x, int n, double (&small)[kSmall], std::vector<double>* heap) {
  double* out = small;
  if (n > static_cast<int>(kSmall)) {
    heap->resize(static_cast<size_t>(n));
    out = heap->data();
  }
  for (int i = 0; i < n; ++i) out[i] = Value(x[i]);
  return out;
}

template <typename T>
std::vector<T>& ScalarScratch(int which) {
  thread_local std::vector<T> buffers[3];
  return buffers[which];
}

// Leaf size of the groups of χ's cap scan.
constexpr int kCapLeafSize = 16;

// Leaf size of χ's direction index (small sets: short leaves, tight boxes).
constexpr int kChiLeafSize = 32;

}  // namespace

absl::Status ChiOptions::Validate() const {
  if (variant != ChiVariant::kAverage && variant != ChiVariant::kLocalLinear &&
      variant != ChiVariant::kScheduledLinear) {
    return absl::InvalidArgumentError(
        "variant: must be kAverage, kLocalLinear or kScheduledLinear");
  }
  if (!(core >= 0.0 && core < 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("core: must be in [0, 1), got ", core));
  }
  if (!(support >= 0.0 && support <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("support: must be in [0, 1], got ", support));
  }
  if (core > 0.0 && support > 0.0 && !(support > core)) {
    return absl::InvalidArgumentError(
        absl::StrCat("support: must exceed core (", core, "), got ", support));
  }
  if (neighbors < 0) {
    return absl::InvalidArgumentError(absl::StrCat("neighbors: must be >= 0, got ", neighbors));
  }
  if (!(bandwidth >= 0.0 && bandwidth < 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("bandwidth: must be in [0, 1), got ", bandwidth));
  }
  if (bandwidth > 0.0 && neighbors != 0) {
    return absl::InvalidArgumentError(
        "neighbors: a fixed bandwidth uses every representative within it; leave neighbors 0");
  }
  if (!(ridge > 0.0) || !std::isfinite(ridge)) {
    return absl::InvalidArgumentError(absl::StrCat("ridge: must be > 0, got ", ridge));
  }
  if (!(context_width >= 0.0) || !std::isfinite(context_width)) {
    return absl::InvalidArgumentError(
        absl::StrCat("context_width: must be finite and >= 0, got ", context_width));
  }
  if (!(context_filter >= 0.0 && context_filter <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("context_filter: must be in [0, 1], got ", context_filter));
  }
  if (!(increment_noise >= 0.0) || !std::isfinite(increment_noise)) {
    return absl::InvalidArgumentError(
        absl::StrCat("increment_noise: must be finite and >= 0, got ", increment_noise));
  }
  if (max_horizon < 1) {
    return absl::InvalidArgumentError(absl::StrCat("max_horizon: must be >= 1, got ", max_horizon));
  }
  return absl::OkStatus();
}

absl::StatusOr<FractalChi> FractalChi::Create(FractalRuleSet set_in, const ChiOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  FMPC_RETURN_IF_ERROR(set_in.CheckConsistent());
  FractalChi chi;
  chi.set_ = std::move(set_in);
  const FractalRuleSet& set = chi.set_;
  chi.options_ = options;
  ChiOptions& o = chi.options_;
  if (o.core == 0.0) o.core = set.options.epsilon;
  if (o.support == 0.0) o.support = std::min(1.0, 3.0 * o.core);
  if (!(o.support > o.core)) {
    return absl::InvalidArgumentError(
        absl::StrCat("support: must exceed core (", o.core, "), got ", o.support));
  }
  const IncrementalLayout& l = set.layout;
  chi.outputs_ = set.options.mode == SimilarityMode::kOutputs;
  chi.p_ = chi.outputs_ ? l.h_size() : l.h_size() + l.c_size();
  if (o.neighbors == 0 && o.bandwidth == 0.0) o.neighbors = 4 * chi.p_ + 4;
  chi.eta_ = set.options.eta;
  FMPC_RETURN_IF_ERROR(chi.GatherRepresentatives());
  chi.FitPrior();
  chi.BuildIndex();
  if (chi.unit_.cols() <= kScanMax && chi.p_ <= kScanMaxDim) chi.BuildCaps();
  chi.SortByLevel();
  chi.level_lo_ = chi.level_.minCoeff();
  chi.level_hi_ = chi.level_.maxCoeff();
  chi.BuildSchedule();
  return chi;
}

// The non-quiescent and the quiescent representatives' known parts, outputs, control patterns
// and context levels, column by column.
absl::Status FractalChi::GatherRepresentatives() {
  const IncrementalLayout& l = set_.layout;
  std::vector<int> active, quiet;
  for (int s = 0; s < set_.size(); ++s) {
    const double kn = set_.x.col(s).segment(l.h_offset(), p_).norm();
    // A representative with a zero known part cannot be scaled onto anything: treat it as
    // quiescent even if τ ran with η = 0.
    (set_.quiescent[static_cast<size_t>(s)] || kn == 0.0 ? quiet : active).push_back(s);
  }
  if (active.empty()) {
    return absl::FailedPreconditionError("set: has no non-quiescent representative");
  }
  auto gather = [&](const std::vector<int>& idx, Eigen::MatrixXd* known, Eigen::MatrixXd* out,
                    Eigen::MatrixXd* ctrl, Eigen::MatrixXd* level) {
    const Eigen::Index a = static_cast<Eigen::Index>(idx.size());
    known->resize(p_, a);
    out->resize(l.ny, a);
    ctrl->resize(l.c_size(), a);
    level->resize(l.nu, a);
    for (Eigen::Index j = 0; j < a; ++j) {
      const int s = idx[static_cast<size_t>(j)];
      known->col(j) = set_.x.col(s).segment(l.h_offset(), p_);
      out->col(j) = set_.x.col(s).segment(l.o_offset(), l.ny);
      ctrl->col(j) = set_.x.col(s).segment(l.c_offset(), l.c_size());
      Eigen::VectorXd lev(l.nu);
      ContextLevel(set_.u_level.col(s).data(), ctrl->col(j).data(), lev.data());
      level->col(j) = lev;
    }
  };
  gather(active, &known_, &out_, &ctrl_, &level_);
  gather(quiet, &q_known_, &q_out_, &q_ctrl_, &q_level_);
  return absl::OkStatus();
}

// Norms and unit directions, and the global homogeneous fit o/‖k‖ ≈ θ0ᵀ k/‖k‖ over all
// representatives: the prior of kLocalLinear's ridge. A tiny relative ridge keeps it defined
// when R does not excite every direction.
void FractalChi::FitPrior() {
  norm2_ = known_.colwise().squaredNorm().transpose();
  unit_ = known_;
  for (Eigen::Index j = 0; j < unit_.cols(); ++j) unit_.col(j) /= std::sqrt(norm2_[j]);
  Eigen::MatrixXd t = out_;
  for (Eigen::Index j = 0; j < t.cols(); ++j) t.col(j) /= std::sqrt(norm2_[j]);
  Eigen::MatrixXd a = unit_ * unit_.transpose();
  a.diagonal().array() += 1e-9 * a.trace() + 1e-300;
  prior_ = a.ldlt().solve(unit_ * t.transpose());
}

// The direction index over k̂_s (folded unless positive_scale_only), with the context levels
// as extra coordinates when there is a context kernel.
void FractalChi::BuildIndex() {
  const IncrementalLayout& l = set_.layout;
  fold_ = !set_.options.positive_scale_only;
  const size_t pu = static_cast<size_t>(p_);
  const size_t nctx = options_.context_width > 0.0 ? static_cast<size_t>(l.nu) : 0;
  const size_t row = pu + nctx;
  std::vector<double> pts(static_cast<size_t>(unit_.cols()) * row);
  for (Eigen::Index j = 0; j < unit_.cols(); ++j) {
    const double flip = fold_ && unit_(0, j) < 0.0 ? -1.0 : 1.0;
    double* pt = &pts[static_cast<size_t>(j) * row];
    for (size_t i = 0; i < pu; ++i) pt[i] = flip * unit_(static_cast<Eigen::Index>(i), j);
    for (size_t i = 0; i < nctx; ++i) pt[pu + i] = level_(static_cast<Eigen::Index>(i), j);
  }
  index_ = internal::DirectionTree<double>(std::move(pts), static_cast<int>(row), kChiLeafSize);
  // sin θ < support ⇔ |cos θ| > √(1 − support²) ⇔ folded chord² < 2 − 2√(1 − support²);
  // inflated for rounding (the candidates are re-tested on their cosines).
  const double support = options_.support;
  support_chord_sq_ = (2.0 - 2.0 * std::sqrt(1.0 - support * support)) * (1.0 + 1e-6) + 1e-12;
}

// Context on one input: the representatives sorted by level, for kLocalLinear's run scan.
void FractalChi::SortByLevel() {
  const IncrementalLayout& l = set_.layout;
  if (options_.context_width > 0.0 && l.nu == 1) {
    const Eigen::Index a = level_.cols();
    by_level_.resize(static_cast<size_t>(a));
    std::iota(by_level_.begin(), by_level_.end(), 0u);
    std::sort(by_level_.begin(), by_level_.end(), [&](uint32_t x, uint32_t y) {
      const double lx = level_(0, x), ly = level_(0, y);
      return lx != ly ? lx < ly : x < y;
    });
    sorted_level_.resize(static_cast<size_t>(a));
    sorted_unit_.resize(p_, a);
    for (Eigen::Index i = 0; i < a; ++i) {
      const Eigen::Index s = static_cast<Eigen::Index>(by_level_[static_cast<size_t>(i)]);
      sorted_level_[static_cast<size_t>(i)] = level_(0, s);
      sorted_unit_.col(i) = unit_.col(s);
    }
  }
}

// kScheduledLinear on one input: θ and the kernel mass on the level grid.
void FractalChi::BuildSchedule() {
  const IncrementalLayout& l = set_.layout;
  if (options_.variant == ChiVariant::kScheduledLinear && l.nu == 1) {
    const int g = kScheduleGrid;
    const double pad = options_.context_width > 0.0 ? options_.context_width : 0.0;
    grid_lo_ = level_lo_ - pad;
    grid_step_ = std::max(1e-12, (level_hi_ + pad - grid_lo_) / (g - 1));
    const size_t block = static_cast<size_t>(p_) * l.ny;
    grid_theta_.resize(block * static_cast<size_t>(g));
    grid_mass_.resize(static_cast<size_t>(g));
    for (int i = 0; i < g; ++i) {
      const double level = grid_lo_ + i * grid_step_;
      FitAtLevel(&level, &grid_theta_[block * static_cast<size_t>(i)],
                 &grid_mass_[static_cast<size_t>(i)]);
    }
  }
}

void FractalChi::BuildCaps() {
  const size_t pu = static_cast<size_t>(p_);
  const size_t a = static_cast<size_t>(unit_.cols());
  // Groups: the leaves of a k-d tree over the folded unit directions (compact in angle).
  std::vector<double> pts(a * pu);
  for (size_t j = 0; j < a; ++j) {
    const Eigen::Index jj = static_cast<Eigen::Index>(j);
    const double flip = unit_(0, jj) < 0.0 ? -1.0 : 1.0;
    for (size_t i = 0; i < pu; ++i)
      pts[j * pu + i] = flip * unit_(static_cast<Eigen::Index>(i), jj);
  }
  const internal::DirectionTree<double> groups(pts, p_, kCapLeafSize);
  std::vector<std::pair<uint32_t, uint32_t>> leaves;
  groups.ForEachLeaf([&](uint32_t b, uint32_t e) { leaves.emplace_back(b, e); });
  // Members in slot order, each group padded to a multiple of four.
  cap_begin_.clear();
  scan_id_.clear();
  for (const auto& [b, e] : leaves) {
    cap_begin_.push_back(static_cast<uint32_t>(scan_id_.size()));
    for (uint32_t slot = b; slot < e; ++slot) scan_id_.push_back(groups.id(slot));
    while (scan_id_.size() % 4 != 0) scan_id_.push_back(UINT32_MAX);
  }
  cap_begin_.push_back(static_cast<uint32_t>(scan_id_.size()));
  scan_stride_ = scan_id_.size();
  scan_unit_.assign(pu * scan_stride_, 0.0f);
  for (size_t k = 0; k < scan_stride_; ++k) {
    if (scan_id_[k] == UINT32_MAX) continue;
    for (size_t i = 0; i < pu; ++i) {
      scan_unit_[i * scan_stride_ + k] = static_cast<float>(
          unit_(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(scan_id_[k])));
    }
  }
  // Caps: centre line c_g and the angle R_g of its farthest member. A member within angle θ of
  // q̂ (up to sign) needs angle(q̂, c_g) ≤ R_g + θ: groups with |⟨q̂, c_g⟩| below the cosine of
  // that (less margins far above float rounding) are skipped. Pads are never visited.
  const size_t groups_count = leaves.size();
  cap_stride_ = (groups_count + 3) / 4 * 4;
  cap_centre_.assign(pu * cap_stride_, 0.0f);
  cap_min_cos2_.assign(cap_stride_, 4.0f);
  const double theta = std::acos(std::max(-1.0, 1.0 - 0.5 * support_chord_sq_));
  for (size_t g = 0; g < groups_count; ++g) {
    Eigen::VectorXd c = Eigen::VectorXd::Zero(p_);
    for (uint32_t slot = leaves[g].first; slot < leaves[g].second; ++slot) {
      c += Eigen::Map<const Eigen::VectorXd>(groups.point(slot), p_);
    }
    const double cn = c.norm();
    double reach = 0.5 * M_PI;  // an empty or degenerate centre: visit always
    if (cn > 0.0) {
      c /= cn;
      double r = 0.0;
      for (uint32_t slot = leaves[g].first; slot < leaves[g].second; ++slot) {
        const double cs =
            std::abs(c.dot(Eigen::Map<const Eigen::VectorXd>(groups.point(slot), p_)));
        r = std::max(r, std::acos(std::min(1.0, cs)));
      }
      reach = r + theta + 1e-3;
    }
    for (size_t i = 0; i < pu; ++i) {
      cap_centre_[i * cap_stride_ + g] = static_cast<float>(c[static_cast<Eigen::Index>(i)]);
    }
    const double min_cos = reach < 0.5 * M_PI ? std::cos(reach) - 1e-5 : 0.0;
    cap_min_cos2_[g] = min_cos > 0.0 ? static_cast<float>(min_cos * min_cos) : -1.0f;
  }
  cap_chord_sq_ = support_chord_sq_;
}

void FractalChi::FitAtLevel(const double* level, double* theta, double* mass) const {
  const int ny = set_.layout.ny, nu = set_.layout.nu;
  const int h_size = set_.layout.h_size();
  const double sigma2 = options_.increment_noise * options_.increment_noise;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(p_, p_), b = Eigen::MatrixXd::Zero(p_, ny);
  double wsum = 0.0;
  for (Eigen::Index s = 0; s < unit_.cols(); ++s) {
    const double w = ContextKernel(level, &level_(0, s), nu, options_.context_width);
    if (!(w > 0.0)) continue;
    wsum += w;
    a.selfadjointView<Eigen::Lower>().rankUpdate(unit_.col(s), w);
    if (sigma2 > 0.0) a.diagonal().head(h_size).array() += w * sigma2 / norm2_[s];
    b.noalias() += w * unit_.col(s) * (out_.col(s).transpose() / std::sqrt(norm2_[s]));
  }
  *mass = wsum;
  Eigen::Map<Eigen::MatrixXd> th(theta, p_, ny);
  if (!(wsum > 0.0)) {
    th = prior_;
    return;
  }
  const double lambda = options_.ridge * wsum;
  a.diagonal().array() += lambda;
  b += lambda * prior_;
  th = a.selfadjointView<Eigen::Lower>().ldlt().solve(b);
}

double FractalChi::Cosine(const double* qhat, Eigen::Index s) const {
  const double* k = &unit_(0, s);
  double cs = 0.0;
  for (int i = 0; i < p_; ++i) cs += k[i] * qhat[i];
  return cs;
}

template <int kP>
void FractalChi::ScanCapsFixed(const float* q, float min_cos2, std::vector<uint32_t>* ids,
                               std::vector<float>* cos2) const {
  using internal::Float4;
  const int p = kP > 0 ? kP : p_;
  Float4 q4[FractalChiScanMaxDim()];
  for (int i = 0; i < p; ++i) q4[i] = internal::Broadcast4(q[i]);
  auto cos4 = [&](const float* u, size_t stride, size_t s) {
    Float4 acc = q4[0] * internal::Load4(u + s);
    for (int i = 1; i < p; ++i)
      acc += q4[i] * internal::Load4(u + static_cast<size_t>(i) * stride + s);
    return acc * acc;
  };
  const Float4 member_min = internal::Broadcast4(min_cos2);
  for (size_t g0 = 0; g0 < cap_stride_; g0 += 4) {
    const Float4 cg = cos4(cap_centre_.data(), cap_stride_, g0);
    const internal::Int4 visit = cg >= internal::Load4(&cap_min_cos2_[g0]);
    if (!internal::Any4(visit)) continue;
    for (size_t k = 0; k < 4; ++k) {
      if (visit[k] == 0) continue;
      const size_t g = g0 + k;
      for (size_t s = cap_begin_[g]; s < cap_begin_[g + 1]; s += 4) {
        const Float4 c2 = cos4(scan_unit_.data(), scan_stride_, s);
        if (!internal::Any4(c2 >= member_min)) continue;
        for (size_t m = 0; m < 4; ++m) {
          if (c2[m] >= min_cos2 && scan_id_[s + m] != UINT32_MAX) {
            ids->push_back(scan_id_[s + m]);
            cos2->push_back(c2[m]);
          }
        }
      }
    }
  }
}

void FractalChi::AllCos2(const float* q, float* cos2_by_rep) const {
  using internal::Float4;
  Float4 q4[FractalChiScanMaxDim()];
  for (int i = 0; i < p_; ++i) q4[i] = internal::Broadcast4(q[i]);
  for (size_t s = 0; s < scan_stride_; s += 4) {
    Float4 acc = q4[0] * internal::Load4(scan_unit_.data() + s);
    for (int i = 1; i < p_; ++i) {
      acc += q4[i] * internal::Load4(scan_unit_.data() + static_cast<size_t>(i) * scan_stride_ + s);
    }
    const Float4 c2 = acc * acc;
    for (size_t m = 0; m < 4; ++m) {
      if (scan_id_[s + m] != UINT32_MAX) cos2_by_rep[scan_id_[s + m]] = c2[m];
    }
  }
}

void FractalChi::ScanCaps(const float* q, float min_cos2, std::vector<uint32_t>* ids,
                          std::vector<float>* cos2) const {
  switch (p_) {
    case 3:
      return ScanCapsFixed<3>(q, min_cos2, ids, cos2);
    case 4:
      return ScanCapsFixed<4>(q, min_cos2, ids, cos2);
    case 5:
      return ScanCapsFixed<5>(q, min_cos2, ids, cos2);
    case 6:
      return ScanCapsFixed<6>(q, min_cos2, ids, cos2);
    case 7:
      return ScanCapsFixed<7>(q, min_cos2, ids, cos2);
    case 8:
      return ScanCapsFixed<8>(q, min_cos2, ids, cos2);
    default:
      return ScanCapsFixed<0>(q, min_cos2, ids, cos2);
  }
}

void FractalChi::Candidates(const double* qhat, double radius_sq, const double* level,
                            std::vector<uint32_t>* ids, std::vector<float>* cos2) const {
  ids->clear();
  cos2->clear();
  if (!cap_begin_.empty() && radius_sq == cap_chord_sq_ && radius_sq < 1.0) {
    // |cos θ| ≥ 1 − r²/2 on the folded sphere, less a margin far above float rounding (a
    // superset, like the tree's; the context box is left to the caller's exact kernel).
    const float min_cos = static_cast<float>(1.0 - 0.5 * radius_sq - 1e-4);
    float qf32[kScanMaxDim];
    for (int i = 0; i < p_; ++i) qf32[i] = static_cast<float>(qhat[i]);
    ScanCaps(qf32, min_cos * min_cos, ids, cos2);
    // Ascending, as the sums need (a handful of ids: insertion sort).
    for (size_t i = 1; i < ids->size(); ++i) {
      const uint32_t v = (*ids)[i];
      const float c = (*cos2)[i];
      size_t j = i;
      for (; j > 0 && (*ids)[j - 1] > v; --j) {
        (*ids)[j] = (*ids)[j - 1];
        (*cos2)[j] = (*cos2)[j - 1];
      }
      (*ids)[j] = v;
      (*cos2)[j] = c;
    }
    return;
  }
  const uint32_t count = static_cast<uint32_t>(unit_.cols());
  const bool slab = level != nullptr && options_.context_width > 0.0;
  if (radius_sq >= 1.0 && !slab) {
    for (uint32_t s = 0; s < count; ++s) ids->push_back(s);
    cos2->assign(ids->size(), std::numeric_limits<float>::quiet_NaN());
    return;
  }
  constexpr int kStack = 64;
  double qbuf[kStack], lobuf[16], hibuf[16];
  std::vector<double> heap;
  double* qf = qbuf;
  double* slab_lo = lobuf;
  double* slab_hi = hibuf;
  const int nu = set_.layout.nu;
  if (p_ > kStack || nu > 16) {
    heap.resize(static_cast<size_t>(index_.dim()) + 2 * static_cast<size_t>(nu));
    qf = heap.data();
    slab_lo = qf + index_.dim();
    slab_hi = slab_lo + nu;
  }
  const double flip = fold_ && qhat[0] < 0.0 ? -1.0 : 1.0;
  for (int i = 0; i < p_; ++i) qf[i] = flip * qhat[i];
  if (slab) {
    // A superset of ‖u − u_s‖ < w (the exact test is the caller's).
    const double w = options_.context_width * (1.0 + 1e-9) + 1e-12;
    for (int i = 0; i < nu; ++i) {
      slab_lo[i] = level[i] - w;
      slab_hi[i] = level[i] + w;
    }
  }
  const bool all = radius_sq >= 1.0;  // slab only: one query, no direction bound
  const double r2 = all ? std::numeric_limits<double>::infinity() : radius_sq;
  auto leaf = [&](uint32_t begin, uint32_t end, uint32_t) {
    for (uint32_t slot = begin; slot < end; ++slot) {
      const double* pt = index_.point(slot);
      double d2 = 0.0;
      for (int i = 0; i < p_; ++i) d2 += (pt[i] - qf[i]) * (pt[i] - qf[i]);
      if (d2 <= r2) ids->push_back(index_.id(slot));
    }
  };
  index_.ForEachLeafInSlab(qf, r2, p_, slab ? slab_lo : nullptr, slab ? slab_hi : nullptr, leaf);
  // The opposite direction, folded, lies within the radius only if q̂ is that close to the fold
  // (x_0 = 0); with radius < 1 the two queries cannot return the same representative.
  if (!all && fold_ && qf[0] * qf[0] < r2) {
    for (int i = 0; i < p_; ++i) qf[i] = -qf[i];
    index_.ForEachLeafInSlab(qf, r2, p_, slab ? slab_lo : nullptr, slab ? slab_hi : nullptr, leaf);
  }
  std::sort(ids->begin(), ids->end());
  cos2->assign(ids->size(), std::numeric_limits<float>::quiet_NaN());
}

template <typename T>
void FractalChi::ContextLevel(const T* u_level, const T* c, T* out) const {
  const int nu = set_.layout.nu, m = set_.layout.m;
  const double lambda = options_.context_filter;
  for (int i = 0; i < nu; ++i) {
    if (lambda == 0.0) {
      out[i] = u_level[i];
      continue;
    }
    // u_{k−j} = u_k − Σ_{l<j} Δu_{k−l}.
    T u = u_level[i], acc = u_level[i];
    double w = 1.0, wsum = 1.0;
    for (int j = 1; j <= m; ++j) {
      u = u - c[(j - 1) * nu + i];
      w *= lambda;
      wsum += w;
      acc += w * u;
    }
    out[i] = acc / wsum;
  }
}

template <typename T>
ChiStepInfo FractalChi::Quiescent(const T* q, const T* c, const T* u_level, T* o) const {
  using std::sqrt;
  const IncrementalLayout& l = set_.layout;
  const double scale = eta_ > 0.0 ? eta_ : 1e-12;
  T den(0.0);
  for (int i = 0; i < l.ny; ++i) o[i] = T(0.0);
  for (Eigen::Index s = 0; s < q_known_.cols(); ++s) {
    double d2v = 0.0;
    for (int i = 0; i < p_; ++i) {
      const double d = Value(q[i]) - q_known_(i, s);
      d2v += d * d;
    }
    if (std::sqrt(d2v) >= options_.support * scale / options_.core) continue;
    T mu(1.0);
    if (std::sqrt(d2v) > scale) {
      T d2(0.0);
      for (int i = 0; i < p_; ++i) {
        const T d = q[i] - q_known_(i, s);
        d2 += d * d;
      }
      mu = Trapezoid(T(sqrt(d2) / scale), 1.0, options_.support / options_.core);
    }
    if (outputs_) {
      const T mc = ControlMembership(c, &q_ctrl_(0, s), l.c_size(), set_.options.control_quantum);
      if (mc < mu) mu = mc;
    }
    mu = mu * ContextKernel(u_level, &q_level_(0, s), l.nu, options_.context_width);
    if (!(mu > 0.0)) continue;
    den += mu;
    for (int i = 0; i < l.ny; ++i) o[i] += mu * q_out_(i, s);
  }
  if (!(den > 0.0)) return ChiStepInfo{1.0, false};  // at rest, a homogeneous model predicts 0
  for (int i = 0; i < l.ny; ++i) o[i] /= den;
  return ChiStepInfo{std::min(1.0, Value(den)), false};
}

template <typename T>
ChiStepInfo FractalChi::Increment(const T* h, const T* c, const T* u_now, T* o) const {
  using std::sqrt;
  const IncrementalLayout& l = set_.layout;
  T lbuf[16];
  std::vector<T> lheap;
  T* u_level = lbuf;
  if (l.nu > 16) {
    lheap.resize(static_cast<size_t>(l.nu));
    u_level = lheap.data();
  }
  ContextLevel(u_now, c, u_level);
  // Known part q = h (outputs) or [h | c] (joint).
  T qbuf[64];
  std::vector<T> qheap;
  T* q = qbuf;
  if (p_ > 64) {
    qheap.resize(static_cast<size_t>(p_));
    q = qheap.data();
  }
  for (int i = 0; i < l.h_size(); ++i) q[i] = h[i];
  if (!outputs_) {
    for (int i = 0; i < l.c_size(); ++i) q[l.h_size() + i] = c[i];
  }
  T nq2(0.0);
  for (int i = 0; i < p_; ++i) nq2 += q[i] * q[i];
  double hn2 = 0.0, cn2 = 0.0;
  for (int i = 0; i < l.h_size(); ++i) hn2 += Value(h[i]) * Value(h[i]);
  for (int i = 0; i < l.c_size(); ++i) cn2 += Value(c[i]) * Value(c[i]);
  const double eta2 = eta_ * eta_;
  if (hn2 < eta2 && (outputs_ || cn2 < eta2)) return Quiescent(q, c, u_level, o);
  if (!(Value(nq2) > 0.0)) {  // outputs mode with h = 0 but η = 0: nothing to scale
    for (int i = 0; i < l.ny; ++i) o[i] = T(0.0);
    return ChiStepInfo{0.0, true};
  }
  if (options_.variant == ChiVariant::kScheduledLinear) return Scheduled(q, u_level, o);
  // q̂ = q/‖q‖; candidates come from the direction index, not a scan over S.
  double qbuf_hat[64];
  std::vector<double> qheap_hat;
  double* qhat = qbuf_hat;
  if (p_ > 64) {
    qheap_hat.resize(static_cast<size_t>(p_));
    qhat = qheap_hat.data();
  }
  {
    const double nq = std::sqrt(Value(nq2));
    for (int i = 0; i < p_; ++i) qhat[i] = Value(q[i]) / nq;
  }
  if (options_.variant == ChiVariant::kLocalLinear) {
    const ChiStepInfo info = LocalLinear(q, c, u_level, nq2, qhat, o);
    if (info.coverage >= 0.0) return info;  // negative: too few candidates, use the average
  }
  const ChiStepInfo averaged = Average(q, c, u_level, nq2, qhat, o);
  if (averaged.coverage >= 0.0) return averaged;
  return Nearest(q, c, u_level, qhat, o);
}

// kAverage's weighted average over the representatives within the support of q̂; coverage −1
// when none fires.
template <typename T>
ChiStepInfo FractalChi::Average(const T* q, const T* c, const T* u_level, const T& nq2,
                                const double* qhat, T* o) const {
  using std::sqrt;
  const IncrementalLayout& l = set_.layout;
  const bool positive = set_.options.positive_scale_only;
  const double core = options_.core, support = options_.support;
  const double cos_support2 = 1.0 - support * support;
  T den(0.0);
  for (int i = 0; i < l.ny; ++i) o[i] = T(0.0);
  double mu_sum = 0.0;
  // Every representative with sin θ < support (the only ones that can fire), ascending.
  std::vector<uint32_t>& ids = Scratch().ids;
  double lv[16];
  std::vector<double> lheap_v;
  const double* level_v = ValuesOf(u_level, l.nu, lv, &lheap_v);
  std::vector<float>& cos2f = Scratch().cos2;
  Candidates(qhat, support_chord_sq_, level_v, &ids, &cos2f);
  // c2 only decides (in the support? in the core?): the scan's float value decides when it is
  // clearly away from both thresholds (float error ≪ kDecide), the exact cosine otherwise.
  const double core2 = core * core;
  for (size_t n = 0; n < ids.size(); ++n) {
    const Eigen::Index s = static_cast<Eigen::Index>(ids[n]);
    const double c2f = static_cast<double>(cos2f[n]);  // NaN: unknown
    const bool clear = !positive && std::abs(c2f - cos_support2) > kDecide &&
                       std::abs((1.0 - c2f) - core2) > kDecide;
    bool in_core;
    if (clear) {
      if (c2f <= cos_support2) continue;
      in_core = !(1.0 - c2f > core2);
    } else {
      const double cs = Cosine(qhat, s);
      if (positive && cs <= 0.0) continue;
      const double c2 = cs * cs;
      if (c2 <= cos_support2) continue;
      in_core = !(std::sqrt(std::max(0.0, 1.0 - c2)) > core);
    }
    T dot(0.0);
    for (int i = 0; i < p_; ++i) dot += q[i] * known_(i, s);
    const T scale = dot / norm2_[s];
    T mu(1.0);
    if (!in_core) {
      const T r2 = 1.0 - dot * dot / (nq2 * norm2_[s]);
      mu = Trapezoid(T(sqrt(r2)), core, support);
    }
    if (outputs_) {
      const T mc = ControlMembership(c, &ctrl_(0, s), l.c_size(), set_.options.control_quantum);
      if (mc < mu) mu = mc;
    }
    mu = mu * ContextKernel(u_level, &level_(0, s), l.nu, options_.context_width);
    if (!(mu > 0.0)) continue;
    den += mu;
    mu_sum += Value(mu);
    const T w = mu * scale;
    for (int i = 0; i < l.ny; ++i) o[i] += w * out_(i, s);
  }
  if (!(den > 0.0)) return ChiStepInfo{-1.0, true};
  for (int i = 0; i < l.ny; ++i) o[i] /= den;
  return ChiStepInfo{std::min(1.0, mu_sum), false};
}

// Nothing fired (an extrapolation): the best-aligned admissible representative of all. With the
// cap scan's data, float cos² of all first: a representative whose float value is below the best
// exact one so far by more than the float error cannot win, and is skipped.
template <typename T>
ChiStepInfo FractalChi::Nearest(const T* q, const T* c, const T* u_level, const double* qhat,
                                T* o) const {
  const IncrementalLayout& l = set_.layout;
  const bool positive = set_.options.positive_scale_only;
  Eigen::Index best = -1;
  double best_abs_cos = -1.0;
  std::vector<float>& all_c2 = Scratch().cos2;
  const bool have_c2 = !scan_unit_.empty();
  if (have_c2) {
    float qf32[kScanMaxDim];
    for (int i = 0; i < p_; ++i) qf32[i] = static_cast<float>(qhat[i]);
    all_c2.assign(static_cast<size_t>(unit_.cols()), 0.0f);
    AllCos2(qf32, all_c2.data());
  }
  for (Eigen::Index s = 0; s < unit_.cols(); ++s) {
    if (have_c2 && static_cast<double>(all_c2[static_cast<size_t>(s)]) + kDecide < best_abs_cos) {
      continue;
    }
    const double cs = Cosine(qhat, s);
    if (positive && cs <= 0.0) continue;
    const double c2 = cs * cs;
    if (!(c2 > best_abs_cos)) continue;
    bool admissible = true;
    if (options_.context_width > 0.0) {
      admissible = Value(ContextKernel(u_level, &level_(0, s), l.nu, options_.context_width)) > 0.0;
    }
    if (admissible && outputs_) {
      admissible =
          Value(ControlMembership(c, &ctrl_(0, s), l.c_size(), set_.options.control_quantum)) > 0.0;
    }
    if (admissible) {
      best_abs_cos = c2;
      best = s;
    }
  }
  if (best < 0) best = 0;
  T dot(0.0);
  for (int i = 0; i < p_; ++i) dot += q[i] * known_(i, best);
  const T scale = dot / norm2_[best];
  for (int i = 0; i < l.ny; ++i) o[i] = scale * out_(i, best);
  return ChiStepInfo{0.0, true};
}

template <typename T>
ChiStepInfo FractalChi::Scheduled(const T* q, const T* u_level, T* o) const {
  const int ny = set_.layout.ny;
  const size_t block = static_cast<size_t>(p_) * ny;
  if (set_.layout.nu == 1) {
    // Linear interpolation between grid levels; clamped outside the grid.
    const T x = (u_level[0] - grid_lo_) / grid_step_;
    const int last = kScheduleGrid - 1;
    int i = static_cast<int>(std::floor(Value(x)));
    i = std::clamp(i, 0, last - 1);
    T f = x - static_cast<double>(i);
    if (f < 0.0) f = T(0.0);
    if (f > 1.0) f = T(1.0);
    const double* t0 = &grid_theta_[block * static_cast<size_t>(i)];
    const double* t1 = t0 + block;
    for (int r = 0; r < ny; ++r) {
      T v(0.0);
      for (int j = 0; j < p_; ++j) {
        const size_t e = static_cast<size_t>(r) * p_ + j;
        v += (t0[e] + f * (t1[e] - t0[e])) * q[j];
      }
      o[r] = v;
    }
    const double fv = std::clamp(Value(x) - i, 0.0, 1.0);
    const double mass = (1.0 - fv) * grid_mass_[static_cast<size_t>(i)] +
                        fv * grid_mass_[static_cast<size_t>(i) + 1];
    return ChiStepInfo{std::min(1.0, mass), !(mass > 0.0)};
  }
  // nu > 1: solve at this level (values only: θ is treated as locally constant in ū).
  std::vector<double> lv(static_cast<size_t>(set_.layout.nu)), th(block);
  for (int i = 0; i < set_.layout.nu; ++i) lv[static_cast<size_t>(i)] = Value(u_level[i]);
  double mass = 0.0;
  FitAtLevel(lv.data(), th.data(), &mass);
  for (int r = 0; r < ny; ++r) {
    T v(0.0);
    for (int j = 0; j < p_; ++j) v += th[static_cast<size_t>(r) * p_ + j] * q[j];
    o[r] = v;
  }
  return ChiStepInfo{std::min(1.0, mass), !(mass > 0.0)};
}

size_t FractalChi::RankNeighbours(const double* uv, const double* cv, const double* qhat,
                                  std::vector<std::pair<double, Eigen::Index>>* ranked) const {
  // The admissible representatives of smallest residual ρ² = 1 − cos² (ties by index, i.e.
  // the order of (ρ², s) pairs): the K + 1 smallest are kept in `best`, ascending, as they are
  // found. With a context on one input the admissible ones are a contiguous run of the
  // representatives sorted by level (the kernel is monotone in |u − u_s|): only that run is
  // scanned, its cosines in one matrix-vector product. Otherwise all are.
  const IncrementalLayout& l = set_.layout;
  const bool positive = set_.options.positive_scale_only;
  const size_t k = static_cast<size_t>(options_.neighbors);
  const double band2 = options_.bandwidth * options_.bandwidth;
  std::vector<std::pair<double, Eigen::Index>>& best = *ranked;
  best.clear();
  size_t admissible = 0;
  const Eigen::Map<const Eigen::VectorXd> qv(qhat, p_);
  double worst = std::numeric_limits<double>::infinity();  // ρ² of the last kept, once full
  if (band2 == 0.0) best.reserve(k + 1);
  auto consider = [&](Eigen::Index s, double cs) __attribute__((always_inline)) {
    if (positive && cs <= 0.0) return;
    if (outputs_ &&
        !(ControlMembership(cv, &ctrl_(0, s), l.c_size(), set_.options.control_quantum) > 0.0)) {
      return;
    }
    ++admissible;
    const double r2 = std::max(0.0, 1.0 - cs * cs);
    if (band2 > 0.0) {  // a fixed bandwidth: every one inside it, unranked
      if (r2 < band2) best.emplace_back(r2, s);
      return;
    }
    // Most are rejected by this one compare once `best` is full.
    if (r2 > worst) return;
    const std::pair<double, Eigen::Index> key(r2, s);
    if (best.size() == k + 1) {
      if (!(key < best.back())) return;
      best.pop_back();
    }
    // Insert in order (the pairs are distinct): shift the larger ones up by one.
    best.push_back(key);
    size_t at = best.size() - 1;
    for (; at > 0 && key < best[at - 1]; --at) best[at] = best[at - 1];
    best[at] = key;
    if (best.size() == k + 1) worst = best.back().first;
  };
  std::vector<double>& cosines = Scratch().cosines;
  if (!by_level_.empty()) {
    const double u = uv[0];
    const double w2 = options_.context_width * options_.context_width;
    auto inside = [&](double us) {
      const double d = u - us;
      return d * d < w2;
    };
    const auto first = std::partition_point(sorted_level_.begin(), sorted_level_.end(),
                                            [&](double us) { return us < u && !inside(us); });
    const auto last = std::partition_point(first, sorted_level_.end(),
                                           [&](double us) { return us <= u || inside(us); });
    const Eigen::Index begin = first - sorted_level_.begin();
    const Eigen::Index n = last - first;
    cosines.resize(static_cast<size_t>(n));
    Eigen::Map<Eigen::VectorXd>(cosines.data(), n).noalias() =
        sorted_unit_.middleCols(begin, n).transpose() * qv;
    for (Eigen::Index i = 0; i < n; ++i) {
      consider(static_cast<Eigen::Index>(by_level_[static_cast<size_t>(begin + i)]),
               cosines[static_cast<size_t>(i)]);
    }
  } else {
    cosines.resize(static_cast<size_t>(unit_.cols()));
    Eigen::Map<Eigen::VectorXd>(cosines.data(), unit_.cols()).noalias() = unit_.transpose() * qv;
    for (Eigen::Index s = 0; s < unit_.cols(); ++s) {
      if (options_.context_width > 0.0 &&
          !(ContextKernel(uv, &level_(0, s), l.nu, options_.context_width) > 0.0)) {
        continue;
      }
      consider(s, cosines[static_cast<size_t>(s)]);
    }
  }
  return admissible;
}

template <typename T>
ChiStepInfo FractalChi::LocalLinear(const T* q, const T* c, const T* u_level, const T& nq2,
                                    const double* qhat, T* o) const {
  const IncrementalLayout& l = set_.layout;
  // Admissibility (context, control pattern) only depends on values.
  double ubuf[16], cbuf[64];
  std::vector<double> uheap, cheap;
  const double* uv = ValuesOf(u_level, l.nu, ubuf, &uheap);
  const double* cv = ValuesOf(c, l.c_size(), cbuf, &cheap);
  std::vector<std::pair<double, Eigen::Index>>& best = Scratch().ranked;
  const size_t k = static_cast<size_t>(options_.neighbors);
  const size_t admissible = RankNeighbours(uv, cv, qhat, &best);
  const bool fixed = options_.bandwidth > 0.0;
  if (!fixed && admissible < static_cast<size_t>(p_) + 1) return ChiStepInfo{-1.0, false};
  auto residual2 = [&](Eigen::Index s) {
    T dot(0.0);
    for (int i = 0; i < p_; ++i) dot += q[i] * known_(i, s);
    return T(1.0 - dot * dot / (nq2 * norm2_[s]));
  };
  // Ranked: `best` holds min(K + 1, admissible) pairs: the first `used` are the neighbourhood,
  // the next one sets the bandwidth, so that weights vanish continuously as representatives
  // enter or leave it. Fixed: `best` is everything inside the bandwidth.
  const size_t used = fixed ? best.size() : std::min(k, admissible - 1);
  T b2(options_.bandwidth * options_.bandwidth);
  if (!fixed) {
    b2 = residual2(best[used].second);
    const double floor2 = options_.core * options_.core;
    if (b2 < floor2) b2 = T(floor2);
  }
  std::vector<std::pair<double, Eigen::Index>>& cand = best;
  // The fit sums in representative order, whatever order the search found them in.
  std::sort(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(used),
            [](const auto& x, const auto& y) { return x.second < y.second; });
  const int p = p_, ny = l.ny;
  const double sigma2 = options_.increment_noise * options_.increment_noise;
  std::vector<T>& a = ScalarScratch<T>(0);
  std::vector<T>& rhs = ScalarScratch<T>(1);
  a.assign(static_cast<size_t>(p) * p, T(0.0));
  rhs.assign(static_cast<size_t>(p) * ny, T(0.0));
  T wsum(0.0);
  double mu_sum = 0.0;
  for (size_t j = 0; j < used; ++j) {
    const Eigen::Index s = cand[j].second;
    const T r2 = residual2(s);
    if (!(r2 < b2)) continue;
    const T t = 1.0 - r2 / b2;
    T w = t * t * ContextKernel(u_level, &level_(0, s), l.nu, options_.context_width);
    if (outputs_) {
      w = w * ControlMembership(c, &ctrl_(0, s), l.c_size(), set_.options.control_quantum);
    }
    if (!(w > 0.0)) continue;
    wsum += w;
    mu_sum += Trapezoid(std::sqrt(cand[j].first), options_.core, options_.support);
    const double inv = 1.0 / std::sqrt(norm2_[s]);
    if (sigma2 > 0.0) {
      for (int r = 0; r < l.h_size(); ++r)
        a[static_cast<size_t>(r) * p + r] += w * (sigma2 / norm2_[s]);
    }
    for (int r = 0; r < p; ++r) {
      const T wz = w * unit_(r, s);
      for (int cc = 0; cc <= r; ++cc) a[static_cast<size_t>(r) * p + cc] += wz * unit_(cc, s);
      for (int i = 0; i < ny; ++i) rhs[static_cast<size_t>(r) * ny + i] += wz * (out_(i, s) * inv);
    }
  }
  if (!fixed && !(wsum > 0.0)) return ChiStepInfo{-1.0, false};
  // Ridge towards the global fit θ0: sparse neighbourhoods fall back on the global
  // incremental model instead of on zero. With a fixed bandwidth it carries one full weight
  // more, so that θ goes to θ0 smoothly as the last representative leaves the bandwidth.
  const T lambda = options_.ridge * (fixed ? wsum + 1.0 : wsum);
  for (int r = 0; r < p; ++r) {
    a[static_cast<size_t>(r) * p + r] += lambda;
    for (int i = 0; i < ny; ++i) rhs[static_cast<size_t>(r) * ny + i] += lambda * prior_(r, i);
    for (int cc = r + 1; cc < p; ++cc)
      a[static_cast<size_t>(r) * p + cc] = a[static_cast<size_t>(cc) * p + r];
  }
  if (!CholeskySolve(a, rhs, p, ny)) return ChiStepInfo{-1.0, false};
  for (int i = 0; i < ny; ++i) {
    T v(0.0);
    for (int r = 0; r < p; ++r) v += rhs[static_cast<size_t>(r) * ny + i] * q[r];
    o[i] = v;
  }
  return ChiStepInfo{std::min(1.0, mu_sum), mu_sum == 0.0};
}

template <typename T>
void FractalChi::Predict(const T* y_hist, const T* u_hist, const T* plan, int steps, T* out,
                         ChiStepInfo* info) const {
  const IncrementalLayout& l = set_.layout;
  const int ny = l.ny, nu = l.nu, n = l.n, m = l.m;
  // y (ny), h (ny·n), c (nu·m), o (ny) in one per-thread buffer: no allocation per call.
  std::vector<T>& buffer = ScalarScratch<T>(2);
  buffer.resize(2 * static_cast<size_t>(ny) + static_cast<size_t>(ny) * n +
                static_cast<size_t>(nu) * m);
  T* y = buffer.data();
  T* h = y + ny;
  T* c = h + ny * n;
  T* o = c + nu * m;
  for (int i = 0; i < ny; ++i) y[i] = y_hist[ny * n + i];
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < ny; ++i) {
      h[static_cast<size_t>(j) * ny + i] = y_hist[(n - j) * ny + i] - y_hist[(n - j - 1) * ny + i];
    }
  }
  // u_{k+t} for t in [−m, steps): hist columns first, then the plan.
  auto u_at = [&](int t, int i) -> const T& {
    return t < 0 ? u_hist[(m + t) * nu + i] : plan[t * nu + i];
  };
  for (int s = 0; s < steps; ++s) {
    for (int j = 0; j < m; ++j) {
      for (int i = 0; i < nu; ++i) {
        c[static_cast<size_t>(j) * nu + i] = u_at(s - j, i) - u_at(s - j - 1, i);
      }
    }
    const ChiStepInfo step = Increment(h, c, &plan[static_cast<std::ptrdiff_t>(s) * nu], o);
    if (info != nullptr) info[s] = step;
    for (int i = 0; i < ny; ++i) {
      y[static_cast<size_t>(i)] += o[static_cast<size_t>(i)];
      out[s * ny + i] = y[static_cast<size_t>(i)];
    }
    for (int j = n - 1; j > 0; --j) {
      for (int i = 0; i < ny; ++i) {
        h[static_cast<size_t>(j) * ny + i] = h[static_cast<size_t>(j - 1) * ny + i];
      }
    }
    for (int i = 0; i < ny; ++i) h[static_cast<size_t>(i)] = o[static_cast<size_t>(i)];
  }
}

template ChiStepInfo FractalChi::Increment<double>(const double*, const double*, const double*,
                                                   double*) const;
template void FractalChi::Predict<double>(const double*, const double*, const double*, int, double*,
                                          ChiStepInfo*) const;
template ChiStepInfo FractalChi::Increment<Jet<>>(const Jet<>*, const Jet<>*, const Jet<>*,
                                                  Jet<>*) const;
template void FractalChi::Predict<Jet<>>(const Jet<>*, const Jet<>*, const Jet<>*, int, Jet<>*,
                                         ChiStepInfo*) const;
template ChiStepInfo FractalChi::Increment<SmallJet>(const SmallJet*, const SmallJet*,
                                                     const SmallJet*, SmallJet*) const;
template void FractalChi::Predict<SmallJet>(const SmallJet*, const SmallJet*, const SmallJet*, int,
                                            SmallJet*, ChiStepInfo*) const;

namespace {

// INVALID_ARGUMENT unless `ranges` has `size` entries, each a valid range ("output_ranges[i]").
absl::Status CheckRanges(const std::vector<EngineeringRange>& ranges, int size, const char* name) {
  if (static_cast<int>(ranges.size()) != size) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": expected ", size, " ranges, got ", ranges.size()));
  }
  for (size_t i = 0; i < ranges.size(); ++i) {
    FMPC_RETURN_IF_ERROR(ValidateRange(absl::StrCat(name, "[", i, "]"), ranges[i]));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::unique_ptr<FractalRulePredictor>> FractalRulePredictor::Create(
    FractalRuleSet set, std::vector<EngineeringRange> output_ranges,
    std::vector<EngineeringRange> input_ranges, const ChiOptions& options) {
  FMPC_RETURN_IF_ERROR(CheckRanges(output_ranges, set.layout.ny, "output_ranges"));
  FMPC_RETURN_IF_ERROR(CheckRanges(input_ranges, set.layout.nu, "input_ranges"));
  FMPC_ASSIGN_OR_RETURN(FractalChi chi, FractalChi::Create(std::move(set), options));
  return std::unique_ptr<FractalRulePredictor>(
      new FractalRulePredictor(std::move(chi), std::move(output_ranges), std::move(input_ranges)));
}

namespace {

// The prediction and its derivative along `directions` ((nu·steps) × k, engineering units), by
// running χ on dual numbers with k components seeded from the directions.
template <typename J>
void PredictWithDerivative(const FractalChi& chi, std::span<const EngineeringRange> y_ranges,
                           std::span<const EngineeringRange> u_ranges, const Eigen::MatrixXd& ys,
                           const Eigen::MatrixXd& us, const Eigen::MatrixXd& plan,
                           const Eigen::MatrixXd& directions, Eigen::MatrixXd* prediction,
                           Eigen::MatrixXd* derivative, ChiStepInfo* info) {
  const int ny = static_cast<int>(ys.rows()), nu = static_cast<int>(us.rows());
  const int steps = static_cast<int>(plan.cols());
  const Eigen::Index k = directions.cols();
  std::vector<J> yj(static_cast<size_t>(ys.size())), uj(static_cast<size_t>(us.size()));
  for (Eigen::Index i = 0; i < ys.size(); ++i) yj[static_cast<size_t>(i)] = J(ys.data()[i]);
  for (Eigen::Index i = 0; i < us.size(); ++i) uj[static_cast<size_t>(i)] = J(us.data()[i]);
  std::vector<J> pj(static_cast<size_t>(nu) * steps);
  for (int j = 0; j < steps; ++j) {
    for (int c = 0; c < nu; ++c) {
      const EngineeringRange& range = u_ranges[static_cast<size_t>(c)];
      const double span = range.span();
      J v((plan(c, j) - range.lo) / span);
      v.v = directions.row(nu * j + c).transpose() / span;  // d(scaled u)/d(engineering u)
      pj[static_cast<size_t>(nu) * j + c] = v;
    }
  }
  std::vector<J> out(static_cast<size_t>(ny) * steps);
  chi.Predict(yj.data(), uj.data(), pj.data(), steps, out.data(), info);
  prediction->resize(ny, steps);
  derivative->setZero(Eigen::Index{ny} * steps, k);
  for (int s = 0; s < steps; ++s) {
    for (int r = 0; r < ny; ++r) {
      const EngineeringRange& range = y_ranges[static_cast<size_t>(r)];
      const double span = range.span();
      const J& o = out[static_cast<size_t>(s) * ny + r];
      (*prediction)(r, s) = range.lo + span * o.a;
      if (o.v.size() == k) derivative->row(ny * s + r) = span * o.v.transpose();
    }
  }
}

}  // namespace

absl::Status FractalRulePredictor::Predict(const History& history, const Eigen::MatrixXd& plan,
                                           Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                                           PredictionQuality* quality) const {
  if (jacobian == nullptr) return Evaluate(history, plan, nullptr, prediction, nullptr, quality);
  const Eigen::MatrixXd identity =
      Eigen::MatrixXd::Identity(nu() * plan.cols(), nu() * plan.cols());
  return Evaluate(history, plan, &identity, prediction, jacobian, quality);
}

absl::Status FractalRulePredictor::PredictAlong(const History& history, const Eigen::MatrixXd& plan,
                                                const Eigen::MatrixXd& directions,
                                                Eigen::MatrixXd* prediction,
                                                Eigen::MatrixXd* sensitivity,
                                                PredictionQuality* quality) const {
  if (sensitivity == nullptr) return absl::InvalidArgumentError("sensitivity: must not be null");
  if (directions.rows() != nu() * plan.cols() || !directions.allFinite()) {
    return absl::InvalidArgumentError("directions: must be finite with nu * plan.cols() rows");
  }
  return Evaluate(history, plan, &directions, prediction, sensitivity, quality);
}

absl::Status FractalRulePredictor::Evaluate(const History& history, const Eigen::MatrixXd& plan,
                                            const Eigen::MatrixXd* directions,
                                            Eigen::MatrixXd* prediction,
                                            Eigen::MatrixXd* derivative,
                                            PredictionQuality* quality) const {
  FMPC_RETURN_IF_ERROR(CheckPredictorArguments(*this, history, plan, chi_.options().max_horizon));
  if (prediction == nullptr) return absl::InvalidArgumentError("prediction: must not be null");
  const Eigen::MatrixXd ys = ScaleRows(history.y, output_ranges_);
  const Eigen::MatrixXd us = ScaleRows(history.u, input_ranges_);
  const int steps = static_cast<int>(plan.cols());
  std::vector<ChiStepInfo> info(static_cast<size_t>(steps));
  if (directions != nullptr) {
    if (directions->cols() <= 64) {
      PredictWithDerivative<SmallJet>(chi_, output_ranges_, input_ranges_, ys, us, plan,
                                      *directions, prediction, derivative, info.data());
    } else {
      PredictWithDerivative<Jet<>>(chi_, output_ranges_, input_ranges_, ys, us, plan, *directions,
                                   prediction, derivative, info.data());
    }
  } else {
    const Eigen::MatrixXd ps = ScaleRows(plan, input_ranges_);
    Eigen::MatrixXd out(ny(), steps);
    chi_.Predict(ys.data(), us.data(), ps.data(), steps, out.data(), info.data());
    *prediction = UnscaleRows(out, output_ranges_);
  }
  if (quality != nullptr) {
    quality->coverage.resize(steps);
    quality->extrapolated_steps = 0;
    for (int s = 0; s < steps; ++s) {
      quality->coverage[s] = info[static_cast<size_t>(s)].coverage;
      quality->extrapolated_steps += info[static_cast<size_t>(s)].extrapolated ? 1 : 0;
    }
  }
  return absl::OkStatus();
}

}  // namespace fmpc
