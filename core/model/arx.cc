#include "core/model/arx.h"

#include <Eigen/QR>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/rules/binary_io.h"
#include "core/timeseries/scaling.h"

namespace fmpc {
namespace {

constexpr std::string_view kArxMagic{"FAX\0", 4};
constexpr uint32_t kArxVersion = 1;
constexpr size_t kMaxArxCoefficients = 1 << 20;

// The regressor of the window ending at row k of scaled outputs ys and inputs us:
// [y_k … y_{k−n}, u_k … u_{k−m}, 1].
void Regressor(const Eigen::MatrixXd& ys, const Eigen::MatrixXd& us, int n, int m, Eigen::Index k,
               Eigen::VectorXd* z) {
  const Eigen::Index ny = ys.cols();
  const Eigen::Index nu = us.cols();
  Eigen::Index at = 0;
  for (int i = 0; i <= n; ++i, at += ny) z->segment(at, ny) = ys.row(k - i).transpose();
  for (int j = 0; j <= m; ++j, at += nu) z->segment(at, nu) = us.row(k - j).transpose();
  (*z)(at) = 1.0;
}

// Scaled coefficients θ (regressor dimension × ny) → engineering-unit A_i, B_j, c.
absl::StatusOr<LinearPredictor> ToEngineering(const ModelSpec& spec, const Eigen::MatrixXd& theta) {
  const int ny = spec.ny();
  const int nu = spec.nu();
  Eigen::VectorXd y_lo(ny), y_span(ny), u_lo(nu), u_span(nu);
  for (int r = 0; r < ny; ++r) {
    y_lo[r] = spec.output_ranges[static_cast<size_t>(r)].lo;
    y_span[r] = spec.output_ranges[static_cast<size_t>(r)].span();
  }
  for (int c = 0; c < nu; ++c) {
    u_lo[c] = spec.input_ranges[static_cast<size_t>(c)].lo;
    u_span[c] = spec.input_ranges[static_cast<size_t>(c)].span();
  }
  // ys_{k+1} = Σ As_i ys + Σ Bs_j us + cs with ys = D_y⁻¹(y − lo_y): A_i = D_y As_i D_y⁻¹,
  // B_j = D_y Bs_j D_u⁻¹, c = lo_y + D_y (cs − Σ As_i D_y⁻¹ lo_y − Σ Bs_j D_u⁻¹ lo_u).
  std::vector<Eigen::MatrixXd> a, b;
  Eigen::VectorXd cs = theta.row(theta.rows() - 1).transpose();
  Eigen::Index at = 0;
  for (int i = 0; i <= spec.output_order; ++i, at += ny) {
    const Eigen::MatrixXd as = theta.middleRows(at, ny).transpose();  // ny × ny
    cs -= as * y_lo.cwiseQuotient(y_span);
    a.push_back(y_span.asDiagonal() * as * y_span.cwiseInverse().asDiagonal());
  }
  for (int j = 0; j <= spec.input_order; ++j, at += nu) {
    const Eigen::MatrixXd bs = theta.middleRows(at, nu).transpose();  // ny × nu
    cs -= bs * u_lo.cwiseQuotient(u_span);
    b.push_back(y_span.asDiagonal() * bs * u_span.cwiseInverse().asDiagonal());
  }
  Eigen::VectorXd c = y_lo + y_span.cwiseProduct(cs);
  return LinearPredictor::Create(std::move(a), std::move(b), std::move(c));
}

}  // namespace

absl::StatusOr<LinearPredictor> FitArx(const ModelSpec& spec,
                                       std::span<const AlignedSegment> segments) {
  FMPC_RETURN_IF_ERROR(spec.Validate());
  const int ny = spec.ny();
  const int nu = spec.nu();
  const int n = spec.output_order;
  const int m = spec.input_order;
  const int lag = std::max(n, m);
  const Eigen::Index dim = ny * (n + 1) + nu * (m + 1) + 1;
  // [R | Qᵀy] of the rows so far (top `dim` rows), then the next block of [z | y] rows.
  Eigen::MatrixXd block(dim + kArxBlockRows, dim + ny);
  Eigen::Index filled = 0;  // rows of the current block after the first `dim`
  bool first = true;
  auto fold = [&] {
    const Eigen::Index rows = first ? filled : dim + filled;
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(first ? block.middleRows(dim, filled)
                                                   : block.topRows(rows));
    Eigen::MatrixXd r = qr.matrixQR().topRows(std::min(rows, dim)).triangularView<Eigen::Upper>();
    block.topRows(dim).setZero();
    block.topRows(r.rows()) = r;
    first = false;
    filled = 0;
  };
  Eigen::VectorXd z(dim);
  int64_t windows = 0;
  for (const AlignedSegment& seg : segments) {
    if (seg.values.cols() < ny + nu) {
      return absl::InvalidArgumentError(absl::StrCat(
          "segments: need ", ny + nu, " columns (outputs, inputs), got ", seg.values.cols()));
    }
    const Eigen::MatrixXd ys = ScaleColumns(seg.values.leftCols(ny), spec.output_ranges);
    const Eigen::MatrixXd us = ScaleColumns(seg.values.middleCols(ny, nu), spec.input_ranges);
    for (Eigen::Index k = lag; k + 1 < seg.rows(); ++k) {
      Regressor(ys, us, n, m, k, &z);
      block.row(dim + filled).head(dim) = z.transpose();
      block.row(dim + filled).tail(ny) = ys.row(k + 1);
      ++windows;
      if (++filled == kArxBlockRows) fold();
    }
  }
  if (windows == 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("history: no window of ", lag + 2, " rows to fit the ARX baseline on"));
  }
  if (filled > 0) fold();
  // R θ = Qᵀy in the minimum-norm sense: with more lags than the data need (or an input that
  // never moved) many θ fit equally well, and the smallest is the one least sensitive to a window
  // the data never showed.
  const Eigen::MatrixXd theta =
      block.topLeftCorner(dim, dim).completeOrthogonalDecomposition().solve(
          block.topRightCorner(dim, ny));
  if (!theta.allFinite()) {
    return absl::FailedPreconditionError("history: the ARX baseline's least-squares fit failed");
  }
  return ToEngineering(spec, theta);
}

std::string EncodeArx(const LinearPredictor& arx) {
  BlobWriter w(kArxMagic, kArxVersion);
  w.PutI32(arx.ny());
  w.PutI32(arx.nu());
  w.PutI32(arx.output_order());
  w.PutI32(arx.input_order());
  for (const Eigen::MatrixXd& a : arx.a()) w.PutDoubles({a.data(), static_cast<size_t>(a.size())});
  for (const Eigen::MatrixXd& b : arx.b()) w.PutDoubles({b.data(), static_cast<size_t>(b.size())});
  w.PutDoubles({arx.offset().data(), static_cast<size_t>(arx.offset().size())});
  return w.Finish();
}

absl::StatusOr<LinearPredictor> DecodeArx(std::string_view blob, const ModelSpec& spec) {
  FMPC_ASSIGN_OR_RETURN(BlobReader r, BlobReader::Open(blob, kArxMagic, 1, kArxVersion));
  int32_t ny = 0, nu = 0, n = 0, m = 0;
  FMPC_RETURN_IF_ERROR(r.GetI32("arx.ny", &ny));
  FMPC_RETURN_IF_ERROR(r.GetI32("arx.nu", &nu));
  FMPC_RETURN_IF_ERROR(r.GetI32("arx.n", &n));
  FMPC_RETURN_IF_ERROR(r.GetI32("arx.m", &m));
  if (ny != spec.ny() || nu != spec.nu() || n != spec.output_order || m != spec.input_order) {
    return absl::InvalidArgumentError(absl::StrCat(
        "arx: stored for ny=", ny, " nu=", nu, " n=", n, " m=", m, ", the model has ny=", spec.ny(),
        " nu=", spec.nu(), " n=", spec.output_order, " m=", spec.input_order));
  }
  auto read = [&r](const char* field, Eigen::Index rows,
                   Eigen::Index cols) -> absl::StatusOr<Eigen::MatrixXd> {
    std::vector<double> v;
    FMPC_RETURN_IF_ERROR(r.GetDoubles(field, kMaxArxCoefficients, &v));
    if (static_cast<Eigen::Index>(v.size()) != rows * cols) {
      return absl::DataLossError(
          absl::StrCat(field, ": expected ", rows * cols, " values, got ", v.size()));
    }
    return Eigen::MatrixXd(Eigen::Map<const Eigen::MatrixXd>(v.data(), rows, cols));
  };
  std::vector<Eigen::MatrixXd> a, b;
  for (int i = 0; i <= n; ++i) {
    FMPC_ASSIGN_OR_RETURN(Eigen::MatrixXd ai, read("arx.a", ny, ny));
    a.push_back(std::move(ai));
  }
  for (int j = 0; j <= m; ++j) {
    FMPC_ASSIGN_OR_RETURN(Eigen::MatrixXd bj, read("arx.b", ny, nu));
    b.push_back(std::move(bj));
  }
  FMPC_ASSIGN_OR_RETURN(Eigen::MatrixXd c, read("arx.offset", ny, 1));
  if (r.remaining() != 0) return absl::DataLossError("arx: trailing bytes");
  return LinearPredictor::Create(std::move(a), std::move(b), Eigen::VectorXd(c.col(0)));
}

}  // namespace fmpc
