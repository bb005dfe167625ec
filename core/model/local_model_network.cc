#include "core/model/local_model_network.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/fractal/fractal_predictor.h"
#include "core/rules/binary_io.h"
#include "core/timeseries/scaling.h"

namespace fmpc {
namespace {

constexpr std::string_view kLmnMagic{"FLM\0", 4};
constexpr uint32_t kLmnVersion = 1;
constexpr size_t kMaxLmnValues = 1 << 22;
// The fit uses at most this many rows, evenly thinned: the local fits cost rows × dim² each,
// and beyond this the coefficients no longer change measurably.
constexpr Eigen::Index kMaxFitRows = 50000;
// Lloyd iterations after the farthest-point start of the centres.
constexpr int kLloydIterations = 10;
// A step whose coverage is below this counts as extrapolated.
constexpr double kExtrapolatedCoverage = 0.2;
// The density that this fraction of the training rows reaches is coverage 1.
constexpr double kCoveredFraction = 0.8;

// The training rows of a fit, scaled: regressors φ_k (ARX order, arx.h), targets y_{k+1} and
// operating points z_k = [y_k; u_k].
struct FitRows {
  Eigen::MatrixXd phi;     // N × d
  Eigen::MatrixXd target;  // N × ny
  Eigen::MatrixXd z;       // N × (ny + nu)
};

// n, m: the orders of the fitted regressor; the rows start where the spec's window (one lag
// longer when the network carries a bias) is full.
absl::StatusOr<FitRows> CollectRows(const ModelSpec& spec, std::span<const AlignedSegment> segments,
                                    int n, int m) {
  const int ny = spec.ny(), nu = spec.nu();
  const int lag = std::max(spec.output_order, spec.input_order);
  const Eigen::Index d = ny * (n + 1) + nu * (m + 1) + 1;
  Eigen::Index total = 0;
  for (const AlignedSegment& seg : segments) {
    if (seg.values.cols() < ny + nu) {
      return absl::InvalidArgumentError(absl::StrCat(
          "segments: need ", ny + nu, " columns (outputs, inputs), got ", seg.values.cols()));
    }
    total += std::max<Eigen::Index>(0, seg.rows() - lag - 1);
  }
  if (total == 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("history: no window of ", lag + 2, " rows to fit the local model network on"));
  }
  const Eigen::Index stride = (total + kMaxFitRows - 1) / kMaxFitRows;
  const Eigen::Index rows = (total + stride - 1) / stride;
  FitRows out;
  out.phi.resize(rows, d);
  out.target.resize(rows, ny);
  out.z.resize(rows, ny + nu);
  Eigen::Index seen = 0, at = 0;
  const Eigen::Index u0 = Eigen::Index{ny} * (n + 1);
  for (const AlignedSegment& seg : segments) {
    const Eigen::MatrixXd ys = ScaleColumns(seg.values.leftCols(ny), spec.output_ranges);
    const Eigen::MatrixXd us = ScaleColumns(seg.values.middleCols(ny, nu), spec.input_ranges);
    for (Eigen::Index k = lag; k + 1 < seg.rows(); ++k, ++seen) {
      if (seen % stride != 0) continue;
      for (int i = 0; i <= n; ++i) out.phi.block(at, Eigen::Index{i} * ny, 1, ny) = ys.row(k - i);
      for (int j = 0; j <= m; ++j)
        out.phi.block(at, u0 + Eigen::Index{j} * nu, 1, nu) = us.row(k - j);
      out.phi(at, d - 1) = 1.0;
      out.target.row(at) = ys.row(k + 1);
      out.z.block(at, 0, 1, ny) = ys.row(k);
      out.z.block(at, ny, 1, nu) = us.row(k);
      ++at;
    }
  }
  out.phi.conservativeResize(at, Eigen::NoChange);
  out.target.conservativeResize(at, Eigen::NoChange);
  out.z.conservativeResize(at, Eigen::NoChange);
  return out;
}

// Centres: farthest-point sampling from the row nearest the mean (spreads them over the
// operating range the data visited), then Lloyd iterations (moves them to where the data are).
// Deterministic. Returns dz × C with C ≤ count (duplicates of one point are not repeated).
Eigen::MatrixXd ChooseCenters(const Eigen::MatrixXd& z, int count) {
  const Eigen::Index rows = z.rows();
  const Eigen::RowVectorXd mean = z.colwise().mean();
  Eigen::Index first = 0;
  (z.rowwise() - mean).rowwise().squaredNorm().minCoeff(&first);
  std::vector<Eigen::Index> picked{first};
  Eigen::VectorXd nearest = (z.rowwise() - z.row(first)).rowwise().squaredNorm();
  while (static_cast<int>(picked.size()) < count) {
    Eigen::Index far = 0;
    if (nearest.maxCoeff(&far) <= 1e-12) break;
    picked.push_back(far);
    nearest = nearest.cwiseMin((z.rowwise() - z.row(far)).rowwise().squaredNorm());
  }
  Eigen::MatrixXd c(z.cols(), static_cast<Eigen::Index>(picked.size()));
  for (size_t i = 0; i < picked.size(); ++i)
    c.col(static_cast<Eigen::Index>(i)) = z.row(picked[i]).transpose();
  for (int it = 0; it < kLloydIterations; ++it) {
    Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(c.rows(), c.cols());
    Eigen::VectorXd cnt = Eigen::VectorXd::Zero(c.cols());
    for (Eigen::Index r = 0; r < rows; ++r) {
      Eigen::Index best = 0;
      (c.colwise() - z.row(r).transpose()).colwise().squaredNorm().minCoeff(&best);
      sum.col(best) += z.row(r).transpose();
      cnt[best] += 1.0;
    }
    for (Eigen::Index i = 0; i < c.cols(); ++i) {
      if (cnt[i] > 0) c.col(i) = sum.col(i) / cnt[i];
    }
  }
  return c;
}

// 1/(2σ²) with σ = width × the mean distance from a centre to its nearest other centre (one
// centre: width × the data's RMS spread).
double GaussianScale(const Eigen::MatrixXd& centers, const Eigen::MatrixXd& z, double width) {
  double spacing = 0.0;
  const Eigen::Index count = centers.cols();
  if (count > 1) {
    for (Eigen::Index i = 0; i < count; ++i) {
      double best = std::numeric_limits<double>::infinity();
      for (Eigen::Index j = 0; j < count; ++j) {
        if (j != i) best = std::min(best, (centers.col(i) - centers.col(j)).squaredNorm());
      }
      spacing += std::sqrt(best);
    }
    spacing /= static_cast<double>(count);
  } else {
    spacing = std::sqrt((z.rowwise() - z.colwise().mean()).rowwise().squaredNorm().mean());
  }
  const double sigma = std::max(width * spacing, 1e-3);
  return 1.0 / (2.0 * sigma * sigma);
}

// argmin Σ_k w_k ‖t_k − x_kᵀβ‖² + ρ ‖β − prior‖² by a Householder QR of the stacked, weighted
// system (lagged outputs are nearly collinear; the normal equations would square that).
Eigen::MatrixXd WeightedRidge(const Eigen::MatrixXd& x, const Eigen::MatrixXd& t,
                              const Eigen::VectorXd& w, const Eigen::MatrixXd& prior, double rho) {
  const Eigen::Index rows = x.rows(), dim = x.cols();
  Eigen::MatrixXd a(rows + dim, dim);
  Eigen::MatrixXd b(rows + dim, t.cols());
  const Eigen::VectorXd sw = w.cwiseSqrt();
  a.topRows(rows) = sw.asDiagonal() * x;
  b.topRows(rows) = sw.asDiagonal() * t;
  const double sr = std::sqrt(rho);
  a.bottomRows(dim) = sr * Eigen::MatrixXd::Identity(dim, dim);
  b.bottomRows(dim) = sr * prior;
  return a.householderQr().solve(b);
}

// D with ψ = Dφ: the increments [Δy_k … Δy_{k−n+1}, Δu_k … Δu_{k−m+1}] of a level regressor.
Eigen::MatrixXd DifferenceMatrix(int ny, int nu, int n, int m) {
  const int d = ny * (n + 1) + nu * (m + 1) + 1;
  Eigen::MatrixXd diff = Eigen::MatrixXd::Zero(ny * n + nu * m, d);
  for (int i = 0; i < n; ++i) {
    for (int r = 0; r < ny; ++r) {
      diff(i * ny + r, i * ny + r) = 1.0;
      diff(i * ny + r, (i + 1) * ny + r) = -1.0;
    }
  }
  const int u0 = ny * (n + 1);
  for (int j = 0; j < m; ++j) {
    for (int c = 0; c < nu; ++c) {
      diff(ny * n + j * nu + c, u0 + j * nu + c) = 1.0;
      diff(ny * n + j * nu + c, u0 + (j + 1) * nu + c) = -1.0;
    }
  }
  return diff;
}

// Validity weights of every row, N × C.
Eigen::MatrixXd RowValidity(const Eigen::MatrixXd& z, const Eigen::MatrixXd& centers, double a) {
  Eigen::MatrixXd w(z.rows(), centers.cols());
  for (Eigen::Index r = 0; r < z.rows(); ++r) {
    Eigen::RowVectorXd e = -a * (centers.colwise() - z.row(r).transpose()).colwise().squaredNorm();
    e = (e.array() - e.maxCoeff()).exp();
    w.row(r) = e / e.sum();
  }
  return w;
}

}  // namespace

absl::Status LocalModelNetworkOptions::Validate() const {
  if (centers < 1 || centers > kMaxCenters) {
    return absl::InvalidArgumentError(
        absl::StrCat("lmn.centers: must be in [1, ", kMaxCenters, "], got ", centers));
  }
  if (!(width > 0.0) || !std::isfinite(width)) {
    return absl::InvalidArgumentError(absl::StrCat("lmn.width: must be > 0, got ", width));
  }
  if (!(anchor >= 0.0 && anchor <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("lmn.anchor: must be in [0, 1], got ", anchor));
  }
  if (!(bias_carry >= 0.0 && bias_carry <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("lmn.bias_carry: must be in [0, 1], got ", bias_carry));
  }
  if (!(ridge > 0.0) || !std::isfinite(ridge)) {
    return absl::InvalidArgumentError(absl::StrCat("lmn.ridge: must be > 0, got ", ridge));
  }
  if (max_horizon < 1 || max_horizon > 100000) {
    return absl::InvalidArgumentError(
        absl::StrCat("lmn.max_horizon: must be in [1, 100000], got ", max_horizon));
  }
  return absl::OkStatus();
}

LocalModelNetwork LocalModelNetwork::Shell(const ModelSpec& spec, int max_horizon) {
  LocalModelNetwork net;
  net.ny_ = spec.ny();
  net.nu_ = spec.nu();
  net.n_ = spec.output_order;
  net.m_ = spec.input_order;
  net.fn_ = net.n_;
  net.fm_ = net.m_;
  net.max_horizon_ = max_horizon;
  net.y_lo_.resize(net.ny_);
  net.y_span_.resize(net.ny_);
  net.u_lo_.resize(net.nu_);
  net.u_span_.resize(net.nu_);
  for (int r = 0; r < net.ny_; ++r) {
    net.y_lo_[r] = spec.output_ranges[static_cast<size_t>(r)].lo;
    net.y_span_[r] = spec.output_ranges[static_cast<size_t>(r)].span();
  }
  for (int c = 0; c < net.nu_; ++c) {
    net.u_lo_[c] = spec.input_ranges[static_cast<size_t>(c)].lo;
    net.u_span_[c] = spec.input_ranges[static_cast<size_t>(c)].span();
  }
  return net;
}

absl::StatusOr<LocalModelNetwork> LocalModelNetwork::Fit(const ModelSpec& spec,
                                                         std::span<const AlignedSegment> segments,
                                                         const LocalModelNetworkOptions& options) {
  FMPC_RETURN_IF_ERROR(spec.Validate());
  FMPC_RETURN_IF_ERROR(options.Validate());
  LocalModelNetwork net = Shell(spec, options.max_horizon);
  // The bias carry needs the one-step residual at the window's newest sample, so the fitted
  // regressor is one lag shorter than the window.
  net.carry_ = options.bias_carry;
  if (net.carry_ > 0.0) {
    net.fn_ = net.n_ - 1;
    net.fm_ = net.m_ - 1;
  }
  FMPC_ASSIGN_OR_RETURN(FitRows rows, CollectRows(spec, segments, net.fn_, net.fm_));
  const int ny = net.ny_;
  const Eigen::Index count = rows.phi.rows();
  net.centers_ = ChooseCenters(rows.z, std::min<int>(options.centers, static_cast<int>(count)));
  net.a_ = GaussianScale(net.centers_, rows.z, options.width);
  const Eigen::MatrixXd w = RowValidity(rows.z, net.centers_, net.a_);
  const Eigen::Index centers = net.centers_.cols();
  const Eigen::Index d = net.regressor_dim();
  const Eigen::MatrixXd diff = DifferenceMatrix(ny, net.nu_, net.fn_, net.fm_);
  const Eigen::MatrixXd psi = rows.phi * diff.transpose();
  const Eigen::MatrixXd delta = rows.target - rows.phi.leftCols(ny);
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(count);
  // Global fits: the ridge targets of the local ones (and, with one centre, the network).
  const double tiny = 1e-10 * static_cast<double>(count);
  const Eigen::MatrixXd level0 =
      WeightedRidge(rows.phi, rows.target, ones, Eigen::MatrixXd::Zero(d, ny), tiny);
  const Eigen::MatrixXd inc0 =
      WeightedRidge(psi, delta, ones, Eigen::MatrixXd::Zero(psi.cols(), ny), tiny);
  Eigen::MatrixXd hold = Eigen::MatrixXd::Zero(d, ny);  // ŷ_{k+1} = y_k
  hold.topRows(ny).setIdentity();
  net.mass_.resize(centers);
  for (Eigen::Index i = 0; i < centers; ++i) {
    const Eigen::VectorXd wi = w.col(i);
    const double rho = options.ridge * std::max(wi.sum(), 1.0);
    const Eigen::MatrixXd level = WeightedRidge(rows.phi, rows.target, wi, level0, rho);
    const Eigen::MatrixXd inc = WeightedRidge(psi, delta, wi, inc0, rho);
    const Eigen::MatrixXd beta_inc = hold + diff.transpose() * inc;
    net.beta_.push_back((1.0 - options.anchor) * beta_inc + options.anchor * level);
    net.mass_[i] = wi.sum() / static_cast<double>(count);
  }
  if (std::any_of(net.beta_.begin(), net.beta_.end(),
                  [](const Eigen::MatrixXd& b) { return !b.allFinite(); })) {
    return absl::FailedPreconditionError("history: the local model network's fit failed");
  }
  std::vector<double> density(static_cast<size_t>(count));
  for (Eigen::Index r = 0; r < count; ++r) {
    const Eigen::VectorXd z = rows.z.row(r).transpose();
    density[static_cast<size_t>(r)] = net.Density(z.data());
  }
  const auto at = density.begin() + static_cast<std::ptrdiff_t>((1.0 - kCoveredFraction) *
                                                                static_cast<double>(count));
  std::nth_element(density.begin(), at, density.end());
  net.density_ref_ = std::max(*at, std::numeric_limits<double>::min());
  return net;
}

void LocalModelNetwork::Validity(const double* z, Eigen::VectorXd* phi,
                                 Eigen::MatrixXd* grad) const {
  const Eigen::Map<const Eigen::VectorXd> zv(z, centers_.rows());
  const Eigen::MatrixXd diff = centers_.colwise() - zv;  // c_i − z
  Eigen::VectorXd e = -a_ * diff.colwise().squaredNorm().transpose();
  e = (e.array() - e.maxCoeff()).exp();
  *phi = e / e.sum();
  if (grad == nullptr) return;
  // ∂Φ_i/∂z = Φ_i (g_i − Σ_j Φ_j g_j), g_i = 2a (c_i − z).
  const Eigen::MatrixXd g = 2.0 * a_ * diff;
  const Eigen::VectorXd gbar = g * *phi;
  *grad = (g.colwise() - gbar) * phi->asDiagonal();
}

double LocalModelNetwork::Density(const double* z) const {
  const Eigen::Map<const Eigen::VectorXd> zv(z, centers_.rows());
  const Eigen::VectorXd e =
      (-a_ * (centers_.colwise() - zv).colwise().squaredNorm().transpose()).array().exp();
  return mass_.dot(e);
}

double LocalModelNetwork::Coverage(const Eigen::VectorXd& z_scaled) const {
  return std::min(1.0, Density(z_scaled.data()) / density_ref_);
}

void LocalModelNetwork::CoverageAlong(const History& history, const Eigen::MatrixXd& plan,
                                      const Eigen::MatrixXd& prediction,
                                      PredictionQuality* quality) const {
  const Eigen::Index steps = plan.cols();
  quality->coverage.resize(steps);
  quality->extrapolated_steps = 0;
  Eigen::VectorXd z(ny_ + nu_);
  for (Eigen::Index t = 0; t < steps; ++t) {
    const Eigen::VectorXd y = t == 0 ? history.y.col(history.y.cols() - 1) : prediction.col(t - 1);
    z << (y - y_lo_).cwiseQuotient(y_span_), (plan.col(t) - u_lo_).cwiseQuotient(u_span_);
    quality->coverage[t] = Coverage(z);
    if (quality->coverage[t] < kExtrapolatedCoverage) ++quality->extrapolated_steps;
  }
}

void LocalModelNetwork::Regressor(const Eigen::MatrixXd& yb, const Eigen::MatrixXd& ub,
                                  Eigen::Index y_col, Eigen::Index u_col,
                                  Eigen::VectorXd* phi) const {
  const Eigen::Index u0 = Eigen::Index{ny_} * (fn_ + 1);
  for (int i = 0; i <= fn_; ++i) {
    phi->segment(Eigen::Index{i} * ny_, ny_) = (yb.col(y_col - i) - y_lo_).cwiseQuotient(y_span_);
  }
  for (int j = 0; j <= fm_; ++j) {
    phi->segment(u0 + Eigen::Index{j} * nu_, nu_) =
        (ub.col(u_col - j) - u_lo_).cwiseQuotient(u_span_);
  }
  (*phi)[phi->size() - 1] = 1.0;
}

Eigen::VectorXd LocalModelNetwork::Step(const Eigen::VectorXd& phi, Eigen::VectorXd* z,
                                        Eigen::VectorXd* valid, Eigen::MatrixXd* local,
                                        Eigen::MatrixXd* grad) const {
  *z << phi.head(ny_), phi.segment(Eigen::Index{ny_} * (fn_ + 1), nu_);
  Validity(z->data(), valid, grad);
  for (int c = 0; c < centers(); ++c) {
    local->col(c) = beta_[static_cast<size_t>(c)].transpose() * phi;
  }
  return *local * *valid;
}

absl::Status LocalModelNetwork::Predict(const History& history, const Eigen::MatrixXd& plan,
                                        Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                                        PredictionQuality* quality) const {
  FMPC_RETURN_IF_ERROR(CheckPredictorArguments(*this, history, plan, max_horizon_));
  if (prediction == nullptr) return absl::InvalidArgumentError("prediction: must not be null");
  const int ny = ny_, nu = nu_, n = n_, m = m_;
  const int steps = static_cast<int>(plan.cols());
  const Eigen::Index d = regressor_dim();
  const Eigen::Index u0 = Eigen::Index{ny} * (fn_ + 1);
  // Engineering-unit buffers, so that a chained call (which receives the predictions in
  // engineering units) computes what one long call does.
  Eigen::MatrixXd yb(ny, n + 1 + steps), ub(nu, m + steps);
  yb.leftCols(n + 1) = history.y;
  ub.leftCols(m) = history.u;
  ub.rightCols(steps) = plan;
  Eigen::VectorXd phi(d), z(ny + nu), valid;
  Eigen::MatrixXd grad, local(ny, centers());
  // The carried bias: the network's one-step residual at y_k, decaying by ρ per step. It
  // depends on the measured window only, not on the plan.
  Eigen::VectorXd bias = Eigen::VectorXd::Zero(ny);
  if (carry_ > 0.0) {
    Regressor(yb, ub, n - 1, m - 1, &phi);
    bias =
        (history.y.col(n) - y_lo_).cwiseQuotient(y_span_) - Step(phi, &z, &valid, &local, nullptr);
  }
  // Sensitivities of the scaled predictions to the scaled plan, one ny × nu·N block per step.
  std::vector<Eigen::MatrixXd> sens;
  if (jacobian != nullptr) sens.reserve(static_cast<size_t>(steps));
  for (int t = 0; t < steps; ++t) {
    Regressor(yb, ub, n + t, m + t, &phi);
    bias *= carry_;
    const Eigen::VectorXd y_next =
        Step(phi, &z, &valid, &local, jacobian != nullptr ? &grad : nullptr) + bias;
    yb.col(n + 1 + t) = y_lo_ + y_span_.cwiseProduct(y_next);
    if (jacobian == nullptr) continue;
    // ∂ŷ/∂φ = Σ Φ_i β_iᵀ, plus the validity's dependence on the operating point.
    Eigen::MatrixXd jphi = Eigen::MatrixXd::Zero(ny, d);
    for (int c = 0; c < centers(); ++c) {
      jphi += valid[c] * beta_[static_cast<size_t>(c)].transpose();
    }
    const Eigen::MatrixXd jz = local * grad.transpose();  // ny × (ny + nu)
    jphi.leftCols(ny) += jz.leftCols(ny);
    jphi.middleCols(u0, nu) += jz.rightCols(nu);
    Eigen::MatrixXd s = Eigen::MatrixXd::Zero(ny, Eigen::Index{nu} * steps);
    for (int i = 0; i <= fn_ && t - i >= 1; ++i) {
      s += jphi.middleCols(Eigen::Index{i} * ny, ny) * sens[static_cast<size_t>(t - i - 1)];
    }
    for (int j = 0; j <= fm_ && t - j >= 0; ++j) {
      s.middleCols(Eigen::Index{t - j} * nu, nu) += jphi.middleCols(u0 + Eigen::Index{j} * nu, nu);
    }
    sens.push_back(std::move(s));
  }
  *prediction = yb.rightCols(steps);
  if (quality != nullptr) CoverageAlong(history, plan, *prediction, quality);
  if (jacobian != nullptr) {
    jacobian->resize(Eigen::Index{ny} * steps, Eigen::Index{nu} * steps);
    const Eigen::VectorXd u_inv = u_span_.cwiseInverse();
    for (int t = 0; t < steps; ++t) {
      for (int j = 0; j < steps; ++j) {
        jacobian->block(Eigen::Index{ny} * t, Eigen::Index{nu} * j, ny, nu) =
            y_span_.asDiagonal() *
            sens[static_cast<size_t>(t)].middleCols(Eigen::Index{nu} * j, nu) * u_inv.asDiagonal();
      }
    }
  }
  return absl::OkStatus();
}

std::string LocalModelNetwork::Encode() const {
  BlobWriter w(kLmnMagic, kLmnVersion);
  w.PutI32(ny_);
  w.PutI32(nu_);
  w.PutI32(n_);
  w.PutI32(m_);
  w.PutI32(centers());
  w.PutF64(carry_);
  w.PutF64(a_);
  w.PutF64(density_ref_);
  w.PutDoubles({centers_.data(), static_cast<size_t>(centers_.size())});
  w.PutDoubles({mass_.data(), static_cast<size_t>(mass_.size())});
  for (const Eigen::MatrixXd& b : beta_) w.PutDoubles({b.data(), static_cast<size_t>(b.size())});
  return w.Finish();
}

absl::StatusOr<LocalModelNetwork> LocalModelNetwork::Decode(std::string_view blob,
                                                            const ModelSpec& spec,
                                                            int max_horizon) {
  FMPC_ASSIGN_OR_RETURN(BlobReader r, BlobReader::Open(blob, kLmnMagic, 1, kLmnVersion));
  int32_t ny = 0, nu = 0, n = 0, m = 0, count = 0;
  FMPC_RETURN_IF_ERROR(r.GetI32("lmn.ny", &ny));
  FMPC_RETURN_IF_ERROR(r.GetI32("lmn.nu", &nu));
  FMPC_RETURN_IF_ERROR(r.GetI32("lmn.n", &n));
  FMPC_RETURN_IF_ERROR(r.GetI32("lmn.m", &m));
  FMPC_RETURN_IF_ERROR(r.GetI32("lmn.centers", &count));
  if (ny != spec.ny() || nu != spec.nu() || n != spec.output_order || m != spec.input_order) {
    return absl::InvalidArgumentError(absl::StrCat(
        "lmn: stored for ny=", ny, " nu=", nu, " n=", n, " m=", m, ", the model has ny=", spec.ny(),
        " nu=", spec.nu(), " n=", spec.output_order, " m=", spec.input_order));
  }
  if (count < 1 || count > LocalModelNetworkOptions::kMaxCenters) {
    return absl::DataLossError(absl::StrCat("lmn.centers: out of range, got ", count));
  }
  LocalModelNetwork net = Shell(spec, max_horizon);
  FMPC_RETURN_IF_ERROR(r.GetF64("lmn.bias_carry", &net.carry_));
  if (!(net.carry_ >= 0.0 && net.carry_ <= 1.0)) {
    return absl::DataLossError("lmn.bias_carry: out of [0, 1]");
  }
  if (net.carry_ > 0.0) {
    net.fn_ = net.n_ - 1;
    net.fm_ = net.m_ - 1;
  }
  FMPC_RETURN_IF_ERROR(r.GetF64("lmn.a", &net.a_));
  FMPC_RETURN_IF_ERROR(r.GetF64("lmn.density_ref", &net.density_ref_));
  auto read = [&r](const char* field, Eigen::Index rows,
                   Eigen::Index cols) -> absl::StatusOr<Eigen::MatrixXd> {
    std::vector<double> v;
    FMPC_RETURN_IF_ERROR(r.GetDoubles(field, kMaxLmnValues, &v));
    if (static_cast<Eigen::Index>(v.size()) != rows * cols) {
      return absl::DataLossError(
          absl::StrCat(field, ": expected ", rows * cols, " values, got ", v.size()));
    }
    return Eigen::MatrixXd(Eigen::Map<const Eigen::MatrixXd>(v.data(), rows, cols));
  };
  FMPC_ASSIGN_OR_RETURN(net.centers_, read("lmn.centers", ny + nu, count));
  FMPC_ASSIGN_OR_RETURN(Eigen::MatrixXd mass, read("lmn.mass", count, 1));
  net.mass_ = mass.col(0);
  for (int c = 0; c < count; ++c) {
    FMPC_ASSIGN_OR_RETURN(Eigen::MatrixXd b, read("lmn.beta", net.regressor_dim(), ny));
    net.beta_.push_back(std::move(b));
  }
  if (r.remaining() != 0) return absl::DataLossError("lmn: trailing bytes");
  if (!(net.a_ > 0.0) || !std::isfinite(net.a_) || !(net.density_ref_ > 0.0) ||
      !net.centers_.allFinite() || !net.mass_.allFinite()) {
    return absl::DataLossError("lmn: non-finite or non-positive parameters");
  }
  return net;
}

}  // namespace fmpc
