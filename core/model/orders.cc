#include "core/model/orders.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/model/arx.h"
#include "core/model/validation.h"
#include "core/nmpc/linear_predictor.h"
#include "core/timeseries/scaling.h"

namespace fmpc {
namespace {

absl::Status CheckOptions(const OrdersOptions& o) {
  auto in = [](const char* field, double v, double lo, double hi) -> absl::Status {
    if (v >= lo && v <= hi) return absl::OkStatus();
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": must be in [", lo, ", ", hi, "], got ", v));
  };
  if (!(o.holdout_fraction > 0.0 && o.holdout_fraction <= 0.9)) {
    return absl::InvalidArgumentError(
        absl::StrCat("holdout_fraction: must be in (0, 0.9], got ", o.holdout_fraction));
  }
  FMPC_RETURN_IF_ERROR(in("horizon", o.horizon, 1, 1000));
  FMPC_RETURN_IF_ERROR(in("max_delay", o.max_delay, 0, 20));
  FMPC_RETURN_IF_ERROR(in("max_output_order", o.max_output_order, 1, 20));
  return in("extra_input_lags", o.extra_input_lags, 0, 10);
}

// The regressors [y_k, y_{k−1}, u_{k} … u_{k−L} of every input, 1] and targets y_{k+1} of every
// window of `segments`, in scaled units.
struct Regression {
  Eigen::MatrixXd x, t;
};

Regression Regressors(const ModelSpec& spec, std::span<const AlignedSegment> segments, int lags) {
  const int ny = spec.ny();
  const int nu = spec.nu();
  const int lag = std::max(1, lags);
  Eigen::Index rows = 0;
  for (const AlignedSegment& s : segments) rows += std::max<Eigen::Index>(0, s.rows() - lag - 1);
  Regression r{Eigen::MatrixXd(rows, 2 * ny + nu * (lags + 1) + 1), Eigen::MatrixXd(rows, ny)};
  Eigen::Index at = 0;
  for (const AlignedSegment& s : segments) {
    const Eigen::MatrixXd ys = ScaleColumns(s.values.leftCols(ny), spec.output_ranges);
    const Eigen::MatrixXd us = ScaleColumns(s.values.middleCols(ny, nu), spec.input_ranges);
    for (Eigen::Index k = lag; k + 1 < s.rows(); ++k, ++at) {
      r.x.row(at).head(ny) = ys.row(k);
      r.x.row(at).segment(ny, ny) = ys.row(k - 1);
      for (int l = 0; l <= lags; ++l) r.x.row(at).segment(2 * ny + l * nu, nu) = us.row(k - l);
      r.x(at, r.x.cols() - 1) = 1.0;
      r.t.row(at) = ys.row(k + 1);
    }
  }
  return r;
}

// Held-out one-step RMSE per output of the least-squares fit on the columns `keep`.
Eigen::VectorXd HeldOutRmse(const Regression& fit, const Regression& held,
                            const std::vector<Eigen::Index>& keep) {
  Eigen::MatrixXd xf(fit.x.rows(), static_cast<Eigen::Index>(keep.size()));
  Eigen::MatrixXd xh(held.x.rows(), xf.cols());
  for (Eigen::Index c = 0; c < xf.cols(); ++c) {
    xf.col(c) = fit.x.col(keep[static_cast<size_t>(c)]);
    xh.col(c) = held.x.col(keep[static_cast<size_t>(c)]);
  }
  const Eigen::MatrixXd theta = xf.colPivHouseholderQr().solve(fit.t);
  const Eigen::MatrixXd e = xh * theta - held.t;
  return (e.colwise().squaredNorm() / static_cast<double>(std::max<Eigen::Index>(1, e.rows())))
      .cwiseSqrt()
      .transpose();
}

// Dead time of input j, samples (step 2 of the file comment): the most leading lags of input j
// the fit can lose while keeping all but kDelayLoss of what the input adds, on the outputs it
// moves at all.
int InputDelay(const ModelSpec& spec, const Regression& fit, const Regression& held, int input,
               int lags) {
  const int ny = spec.ny();
  const int nu = spec.nu();
  // Columns without input j's lags before d (d = lags + 1: without input j).
  auto columns = [&](int d) {
    std::vector<Eigen::Index> keep;
    for (Eigen::Index c = 0; c < fit.x.cols(); ++c) {
      const Eigen::Index u = c - 2 * Eigen::Index{ny};
      const bool is_j = u >= 0 && c + 1 < fit.x.cols() && u % nu == input;
      if (!is_j || u / nu >= d) keep.push_back(c);
    }
    return keep;
  };
  const Eigen::VectorXd full = HeldOutRmse(fit, held, columns(0));
  const Eigen::VectorXd without = HeldOutRmse(fit, held, columns(lags + 1));
  std::vector<bool> sees(static_cast<size_t>(ny));
  bool any = false;
  for (int r = 0; r < ny; ++r) {
    sees[static_cast<size_t>(r)] = full[r] < (1.0 - kDelaySignificance) * without[r];
    any = any || sees[static_cast<size_t>(r)];
  }
  if (!any) return 0;
  for (int d = 1; d <= lags; ++d) {
    const Eigen::VectorXd e = HeldOutRmse(fit, held, columns(d));
    for (int r = 0; r < ny; ++r) {
      if (!sees[static_cast<size_t>(r)]) continue;
      const double margin = kDelayLoss * (without[r] - full[r]);
      // Predicting clearly better without the leading lags means the linear fit is not one to
      // read a dead time from (the plant is far from linear on these data): claim none.
      if (e[r] < full[r] - margin) return 0;
      if (e[r] > full[r] + margin) return d - 1;
    }
  }
  return lags;
}

double Score(const OrdersCandidate& c) { return std::max(c.free_run_pct, c.horizon_pct); }

}  // namespace

absl::StatusOr<OrdersChoice> ChooseOrders(const ModelSpec& spec,
                                          std::span<const AlignedSegment> segments,
                                          const OrdersOptions& options) {
  FMPC_RETURN_IF_ERROR(CheckOptions(options));
  ModelSpec base = spec;
  base.output_order = 1;
  base.input_order = 1;
  FMPC_RETURN_IF_ERROR(base.Validate());
  const int longest_lag =
      std::max(options.max_delay + options.extra_input_lags + 1, options.max_output_order);
  HoldoutSplit split = SplitHoldout(std::vector<AlignedSegment>(segments.begin(), segments.end()),
                                    options.holdout_fraction, longest_lag + options.horizon + 2);
  OrdersChoice choice;
  for (const AlignedSegment& s : split.fit) choice.fit_rows += s.rows();
  for (const AlignedSegment& s : split.held_out) choice.holdout_rows += s.rows();
  if (split.held_out.empty() || choice.fit_rows < 10 * int64_t{longest_lag + 2}) {
    int64_t rows = 0;
    for (const AlignedSegment& s : segments) rows += s.rows();
    return absl::FailedPreconditionError(absl::StrCat(
        "history: ", rows, " grid rows in ", segments.size(),
        " gap-free stretches are too few to choose the orders (hold out ", options.holdout_fraction,
        " and fit on the rest); a tag without a sample for longer than fractal.max_hold_s ends a "
        "stretch (export values at Ts, or raise max_hold_s), else give output_order and "
        "input_order"));
  }
  ValidationOptions vo;
  vo.holdout_fraction = options.holdout_fraction;
  vo.horizon = options.horizon;
  vo.max_call_horizon = std::numeric_limits<int>::max();

  // The regression reaches two lags past the longest dead time looked for, so that the response
  // after the dead time is in it (fewer for many inputs, to bound its width).
  const int lags = std::clamp(400 / std::max(1, spec.nu()) - 1, 1, options.max_delay + 2);
  const Regression fit = Regressors(spec, split.fit, lags);
  const Regression held = Regressors(spec, split.held_out, lags);
  int longest_delay = 0;
  for (int j = 0; j < spec.nu(); ++j) {
    choice.input_delay.push_back(std::min(options.max_delay, InputDelay(spec, fit, held, j, lags)));
    longest_delay = std::max(longest_delay, choice.input_delay.back());
  }

  const int m_lo = std::max(1, longest_delay);
  for (int n = 1; n <= options.max_output_order; ++n) {
    for (int m = m_lo; m <= m_lo + options.extra_input_lags; ++m) {
      ModelSpec s = base;
      s.output_order = n;
      s.input_order = m;
      OrdersCandidate c{n, m, HUGE_VAL, HUGE_VAL};
      absl::StatusOr<LinearPredictor> arx = FitArx(s, split.fit);
      if (arx.ok()) {
        const PredictorScore score = ScorePredictor(*arx, split.held_out, s, vo);
        if (std::isfinite(score.worst_pct.free_run)) c.free_run_pct = score.worst_pct.free_run;
        if (std::isfinite(score.worst_pct.horizon)) c.horizon_pct = score.worst_pct.horizon;
      }
      choice.candidates.push_back(c);
    }
  }
  double best = HUGE_VAL;
  for (const OrdersCandidate& c : choice.candidates) best = std::min(best, Score(c));
  if (!std::isfinite(best)) {
    return absl::FailedPreconditionError("history: no ARX of the candidate orders could be fitted");
  }
  size_t pick = choice.candidates.size();
  for (size_t i = 0; i < choice.candidates.size(); ++i) {
    const OrdersCandidate& c = choice.candidates[i];
    if (Score(c) > (1.0 + kOrdersTolerance) * best) continue;
    if (pick == choice.candidates.size() ||
        c.output_order + c.input_order <
            choice.candidates[pick].output_order + choice.candidates[pick].input_order) {
      pick = i;
    }
  }
  choice.output_order = choice.candidates[pick].output_order;
  choice.input_order = choice.candidates[pick].input_order;
  return choice;
}

}  // namespace fmpc
