#include "core/pid/pid.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"

namespace fmpc {

std::string PidTuning::ToString() const {
  return absl::StrFormat("Kc=%.6g, tauI=%.6g, tauD=%.6g, N=%.6g", kc, tau_i, tau_d,
                         derivative_filter);
}

absl::Status PidTuning::Validate() const {
  if (!std::isfinite(kc)) return absl::InvalidArgumentError("kc: must be finite");
  if (!(tau_i > 0.0) || !std::isfinite(tau_i)) {
    return absl::InvalidArgumentError(absl::StrCat("tau_i: must be finite and > 0, got ", tau_i));
  }
  if (!(tau_d >= 0.0) || !std::isfinite(tau_d)) {
    return absl::InvalidArgumentError(absl::StrCat("tau_d: must be finite and >= 0, got ", tau_d));
  }
  if (!(derivative_filter > 0.0) || !std::isfinite(derivative_filter)) {
    return absl::InvalidArgumentError(
        absl::StrCat("derivative_filter: must be finite and > 0, got ", derivative_filter));
  }
  return absl::OkStatus();
}

absl::Status PidOptions::Validate() const {
  FMPC_RETURN_IF_ERROR(tuning.Validate());
  if (!(ts > 0.0) || !std::isfinite(ts)) {
    return absl::InvalidArgumentError(absl::StrCat("ts: must be finite and > 0, got ", ts));
  }
  if (!(u_min < u_max)) {
    return absl::InvalidArgumentError(
        absl::StrCat("u_min: must be < u_max, got ", u_min, " and ", u_max));
  }
  if (!(du_max > 0.0)) {
    return absl::InvalidArgumentError(absl::StrCat("du_max: must be > 0, got ", du_max));
  }
  return absl::OkStatus();
}

absl::StatusOr<PidController> PidController::Create(const PidOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  return PidController(options);
}

void PidController::Reset(double u0, double y0, double r0) {
  u_ = u0;
  y_prev_ = y0;
  e_prev_ = r0 - y0;
  d_prev_ = 0.0;
}

absl::StatusOr<double> PidController::Update(double r, double y) {
  if (!std::isfinite(r)) return absl::InvalidArgumentError("setpoint: must be finite");
  if (!std::isfinite(y)) return absl::InvalidArgumentError("measurement: must be finite");
  const PidTuning& t = options_.tuning;
  const double ts = options_.ts;
  const double e = r - y;
  double d = 0.0;
  if (t.tau_d > 0.0) {
    const double tf = t.tau_d / t.derivative_filter;
    d = tf / (tf + ts) * d_prev_ + t.tau_d / (tf + ts) * (y - y_prev_);
  }
  const double du = t.kc * ((e - e_prev_) + ts / t.tau_i * e) - t.kc * (d - d_prev_);
  double u = u_ + std::clamp(du, -options_.du_max, options_.du_max);
  u = std::clamp(u, options_.u_min, options_.u_max);
  e_prev_ = e;
  y_prev_ = y;
  d_prev_ = d;
  u_ = u;
  return u;
}

}  // namespace fmpc
