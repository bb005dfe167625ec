#include "core/pid/fopdt.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"

namespace fmpc {

namespace {

// First time the normalized response z crosses `level`, interpolated; −1 if never.
double CrossingTime(const Eigen::VectorXd& t, const Eigen::VectorXd& z, int start, double level) {
  for (int i = std::max(start, 1); i < t.size(); ++i) {
    if (z[i] >= level) {
      if (i == start || z[i] == z[i - 1]) return t[i];
      const double a = (level - z[i - 1]) / (z[i] - z[i - 1]);
      return t[i - 1] + std::clamp(a, 0.0, 1.0) * (t[i] - t[i - 1]);
    }
  }
  return -1.0;
}

}  // namespace

std::string Fopdt::ToString() const {
  return absl::StrFormat("k=%.6g, tau=%.6g, theta=%.6g", gain, tau, theta);
}

absl::Status FopdtFitOptions::Validate() const {
  if (!(final_fraction > 0.0 && final_fraction <= 0.5)) {
    return absl::InvalidArgumentError(
        absl::StrCat("final_fraction: must be in (0, 0.5], got ", final_fraction));
  }
  if (!(min_signal_to_noise > 0.0)) {
    return absl::InvalidArgumentError("min_signal_to_noise: must be > 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<FopdtFitSummary> IdentifyFopdt(const Eigen::VectorXd& t, const Eigen::VectorXd& y,
                                              double t_step, double y0, double du,
                                              const FopdtFitOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  if (t.size() != y.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("y: expected ", t.size(), " samples (as t), got ", y.size()));
  }
  if (t.size() < 5) return absl::InvalidArgumentError("t: need at least 5 samples");
  if (!t.allFinite() || !y.allFinite() || !std::isfinite(t_step) || !std::isfinite(y0)) {
    return absl::InvalidArgumentError("t, y, t_step, y0: must be finite");
  }
  if (!(du != 0.0) || !std::isfinite(du)) {
    return absl::InvalidArgumentError("du: must be finite and non-zero");
  }
  for (int i = 1; i < t.size(); ++i) {
    if (!(t[i] > t[i - 1])) return absl::InvalidArgumentError("t: must be strictly increasing");
  }
  FopdtFitSummary s;
  const int n = static_cast<int>(t.size());
  const int tail = std::max(1, static_cast<int>(options.final_fraction * n));
  const double y_final = y.tail(tail).mean();
  const double change = y_final - y0;
  int start = 0;
  while (start < n && t[start] < t_step) ++start;
  double noise = 0.0;
  for (int i = 0; i < start; ++i) noise = std::max(noise, std::abs(y[i] - y0));
  if (!(std::abs(change) > options.min_signal_to_noise * std::max(noise, 1e-12))) {
    s.termination = FopdtFitSummary::Termination::kNoResponse;
    s.message = absl::StrCat("output change ", change, " is below the noise level ", noise);
    return s;
  }
  const Eigen::VectorXd z = (y.array() - y0) / change;
  const double t28 = CrossingTime(t, z, start, 0.283);
  const double t63 = CrossingTime(t, z, start, 0.632);
  if (t28 < 0.0 || t63 < 0.0) {
    s.termination = FopdtFitSummary::Termination::kUnsettled;
    s.message = "the response never reached 63 % of its final change";
    return s;
  }
  s.fopdt.gain = change / du;
  s.fopdt.tau = std::max(1.5 * (t63 - t28), 1e-9 * (t[n - 1] - t[0]));
  s.fopdt.theta = std::max(t63 - t_step - s.fopdt.tau, 0.0);
  double sse = 0.0;
  for (int i = 0; i < n; ++i) {
    const double tt = t[i] - t_step - s.fopdt.theta;
    const double model = y0 + (tt > 0.0 ? change * (1.0 - std::exp(-tt / s.fopdt.tau)) : 0.0);
    sse += (y[i] - model) * (y[i] - model);
  }
  s.rms_error = std::sqrt(sse / n);
  s.termination = FopdtFitSummary::Termination::kConverged;
  s.message = absl::StrCat("two-point fit: ", s.fopdt.ToString(), ", rms ", s.rms_error);
  return s;
}

absl::Status SimcOptions::Validate() const {
  if (!(tau_c >= 0.0) || !std::isfinite(tau_c)) {
    return absl::InvalidArgumentError(absl::StrCat("tau_c: must be finite and >= 0, got ", tau_c));
  }
  if (!(ts >= 0.0) || !std::isfinite(ts)) {
    return absl::InvalidArgumentError(absl::StrCat("ts: must be finite and >= 0, got ", ts));
  }
  return absl::OkStatus();
}

absl::StatusOr<PidTuning> SimcTuning(const Fopdt& model, const SimcOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  if (!std::isfinite(model.gain) || model.gain == 0.0) {
    return absl::InvalidArgumentError("gain: must be finite and non-zero");
  }
  if (!(model.tau > 0.0)) return absl::InvalidArgumentError("tau: must be > 0");
  if (!(model.theta >= 0.0)) return absl::InvalidArgumentError("theta: must be >= 0");
  const double theta = model.theta + 0.5 * options.ts;
  const double tau_c = options.tau_c > 0.0 ? options.tau_c : theta;
  if (!(tau_c + theta > 0.0)) {
    return absl::InvalidArgumentError("tau_c: must be > 0 when the delay is zero");
  }
  PidTuning t;
  if (options.type == SimcOptions::Type::kPi) {
    t.kc = model.tau / (model.gain * (tau_c + theta));
    t.tau_i = std::min(model.tau, 4.0 * (tau_c + theta));
    t.tau_d = 0.0;
    return t;
  }
  // Series form: the SIMC PI settings with τD = θ/3 (improved SIMC)…
  const double tau_d = theta / 3.0;
  const double kc = model.tau / (model.gain * (tau_c + theta));
  const double tau_i = std::min(model.tau, 4.0 * (tau_c + theta));
  // …converted to the ideal form.
  t.kc = kc * (1.0 + tau_d / tau_i);
  t.tau_i = tau_i + tau_d;
  t.tau_d = tau_i * tau_d / (tau_i + tau_d);
  return t;
}

}  // namespace fmpc
