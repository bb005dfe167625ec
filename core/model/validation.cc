#include "core/model/validation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace fmpc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Sums of squared errors per output of one measure; +∞ once a prediction failed.
struct ErrorSum {
  Eigen::VectorXd sse;
  int64_t count = 0;
  bool failed = false;

  explicit ErrorSum(int ny) : sse(Eigen::VectorXd::Zero(ny)) {}
  void Add(const Eigen::VectorXd& predicted, const Eigen::VectorXd& measured) {
    if (!predicted.allFinite()) {
      failed = true;
      return;
    }
    sse += (predicted - measured).cwiseAbs2();
    ++count;
  }
  double Rmse(int r) const {
    if (failed) return kInf;
    return count == 0 ? kNaN : std::sqrt(sse[r] / static_cast<double>(count));
  }
};

struct Window {
  const AlignedSegment* segment;
  Eigen::Index k;
};

// Every window k in [lag, rows − 1 − ahead] of every segment, evenly thinned to the cap.
std::vector<Window> Windows(std::span<const AlignedSegment> segments, int lag, int ahead) {
  std::vector<Window> all;
  for (const AlignedSegment& seg : segments) {
    for (Eigen::Index k = lag; k + ahead <= seg.rows() - 1; ++k) all.push_back({&seg, k});
  }
  if (all.size() <= static_cast<size_t>(kMaxScoredWindows)) return all;
  std::vector<Window> thinned;
  thinned.reserve(kMaxScoredWindows);
  const double stride = static_cast<double>(all.size()) / kMaxScoredWindows;
  for (int i = 0; i < kMaxScoredWindows; ++i) {
    thinned.push_back(all[static_cast<size_t>(i * stride)]);
  }
  return thinned;
}

History WindowOf(const Eigen::MatrixXd& y, const Eigen::MatrixXd& values, int ny, int nu, int n,
                 int m, Eigen::Index k) {
  History h;
  h.y = y.block(k - n, 0, n + 1, ny).transpose();
  h.u = values.block(k - m, ny, m, nu).transpose();
  return h;
}

// ŷ_{k+ahead|k} error at each window.
void ScoreAhead(const Predictor& p, std::span<const AlignedSegment> segments, int ahead,
                ErrorSum* sum) {
  const int ny = p.ny(), nu = p.nu(), n = p.output_order(), m = p.input_order();
  Eigen::MatrixXd prediction;
  for (const Window& w : Windows(segments, std::max(n, m), ahead)) {
    const Eigen::MatrixXd& v = w.segment->values;
    const History h = WindowOf(v, v, ny, nu, n, m, w.k);
    const Eigen::MatrixXd plan = v.block(w.k, ny, ahead, nu).transpose();
    if (!p.Predict(h, plan, &prediction, nullptr, nullptr).ok()) {
      sum->failed = true;
      return;
    }
    sum->Add(prediction.col(ahead - 1), v.row(w.k + ahead).head(ny).transpose());
  }
}

// The simulation of each segment from its first window, predictions fed back.
void ScoreFreeRun(const Predictor& p, std::span<const AlignedSegment> segments, int max_call,
                  ErrorSum* sum) {
  const int ny = p.ny(), nu = p.nu(), n = p.output_order(), m = p.input_order();
  const int lag = std::max(n, m);
  Eigen::MatrixXd prediction;
  for (const AlignedSegment& seg : segments) {
    const Eigen::MatrixXd& v = seg.values;
    if (seg.rows() - 1 <= lag) continue;
    Eigen::MatrixXd y = v.leftCols(ny);  // rows after `lag` are overwritten by the simulation
    for (Eigen::Index t = lag; t < seg.rows() - 1;) {
      const Eigen::Index steps = std::min<Eigen::Index>(max_call, seg.rows() - 1 - t);
      const History h = WindowOf(y, v, ny, nu, n, m, t);
      const Eigen::MatrixXd plan = v.block(t, ny, steps, nu).transpose();
      if (!p.Predict(h, plan, &prediction, nullptr, nullptr).ok() || !prediction.allFinite()) {
        sum->failed = true;
        return;
      }
      y.middleRows(t + 1, steps) = prediction.transpose();
      t += steps;
    }
    for (Eigen::Index r = lag + 1; r < seg.rows(); ++r) {
      sum->Add(y.row(r).transpose(), v.row(r).head(ny).transpose());
    }
  }
}

double WorstPct(const std::vector<OutputErrors>& outputs, const ModelSpec& spec,
                double OutputErrors::*measure) {
  double worst = kNaN;
  for (size_t r = 0; r < outputs.size(); ++r) {
    const double pct = 100.0 * (outputs[r].*measure) / spec.output_ranges[r].span();
    if (std::isnan(pct)) continue;
    worst = std::isnan(worst) ? pct : std::max(worst, pct);
  }
  return worst;
}

std::string Pct(double v) {
  return std::isinf(v) ? std::string("diverged") : absl::StrFormat("%.3g %% of span", v);
}

// "free-run RMSE 4.1 % of span, ARX 2.3 %" when `candidate` is worse than (1 + margin) × `ref`.
void Compare(const char* measure, double candidate, double ref, const char* ref_name, double margin,
             GateVerdict* verdict) {
  if (std::isnan(candidate) || std::isnan(ref)) return;
  if (candidate <= (1.0 + margin) * ref + kGateFloorPct) return;
  verdict->pass = false;
  if (!verdict->reason.empty()) verdict->reason += "; ";
  verdict->reason += absl::StrCat(measure, " RMSE ", Pct(candidate), ", ", ref_name, " ", Pct(ref));
}

}  // namespace

GateVerdict JudgeActivation(const ValidationReport& report, double margin) {
  GateVerdict verdict;
  if (!report.validated) return verdict;
  const std::string horizon = absl::StrCat(report.horizon, "-step");
  if (std::isnan(report.model.worst_pct.horizon)) {
    // No held-out run is long enough for one N0-step window: what is held out cannot show
    // whether the model predicts as far as the controller looks.
    verdict.pass = false;
    verdict.reason =
        absl::StrCat("the hold-out (", report.holdout_rows, " rows) is too short for a ", horizon,
                     " check; rebuild with more history, or activate by hand");
    return verdict;
  }
  Compare("free-run", report.model.worst_pct.free_run, report.arx.worst_pct.free_run, "ARX", margin,
          &verdict);
  Compare(horizon.c_str(), report.model.worst_pct.horizon, report.arx.worst_pct.horizon, "ARX",
          margin, &verdict);
  if (report.has_active) {
    Compare("free-run", report.model.worst_pct.free_run, report.active.worst_pct.free_run,
            "active version", margin, &verdict);
    Compare(horizon.c_str(), report.model.worst_pct.horizon, report.active.worst_pct.horizon,
            "active version", margin, &verdict);
  }
  return verdict;
}

absl::Status ValidationOptions::Validate() const {
  if (!(holdout_fraction >= 0.0 && holdout_fraction <= 0.9)) {
    return absl::InvalidArgumentError(
        absl::StrCat("holdout_fraction: must be in [0, 0.9], got ", holdout_fraction));
  }
  if (horizon < 1 || horizon > 1000) {
    return absl::InvalidArgumentError(absl::StrCat("horizon: must be in [1, 1000], got ", horizon));
  }
  if (max_call_horizon < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_call_horizon: must be >= 1, got ", max_call_horizon));
  }
  return absl::OkStatus();
}

HoldoutSplit SplitHoldout(std::vector<AlignedSegment> segments, double fraction, int64_t min_rows) {
  HoldoutSplit split;
  int64_t total = 0;
  for (const AlignedSegment& s : segments) total += s.rows();
  int64_t need = std::llround(fraction * static_cast<double>(total));
  while (!segments.empty() && need >= min_rows) {
    AlignedSegment seg = std::move(segments.back());
    segments.pop_back();
    if (seg.rows() <= need || seg.rows() - need < min_rows) {
      need -= seg.rows();
      split.held_out.push_back(std::move(seg));
      continue;
    }
    const int64_t keep = seg.rows() - need;
    AlignedSegment tail{seg.time_us(keep), seg.ts_us, seg.values.bottomRows(need)};
    seg.values.conservativeResize(keep, Eigen::NoChange);
    split.held_out.push_back(std::move(tail));
    segments.push_back(std::move(seg));
    need = 0;
  }
  std::reverse(split.held_out.begin(), split.held_out.end());
  split.fit = std::move(segments);
  return split;
}

PredictorScore ScorePredictor(const Predictor& predictor, std::span<const AlignedSegment> held_out,
                              const ModelSpec& spec, const ValidationOptions& options) {
  const int ny = predictor.ny();
  ErrorSum one(ny), ahead(ny), free(ny);
  ScoreAhead(predictor, held_out, 1, &one);
  ScoreAhead(predictor, held_out, std::min(options.horizon, options.max_call_horizon), &ahead);
  ScoreFreeRun(predictor, held_out, options.max_call_horizon, &free);
  PredictorScore score;
  score.outputs.resize(static_cast<size_t>(ny));
  for (int r = 0; r < ny; ++r) {
    score.outputs[static_cast<size_t>(r)] = {one.Rmse(r), ahead.Rmse(r), free.Rmse(r)};
  }
  score.worst_pct = {WorstPct(score.outputs, spec, &OutputErrors::one_step),
                     WorstPct(score.outputs, spec, &OutputErrors::horizon),
                     WorstPct(score.outputs, spec, &OutputErrors::free_run)};
  return score;
}

}  // namespace fmpc
