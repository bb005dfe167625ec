#include "plants/prbs.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace fmpc {

namespace {

absl::Status CheckSized(const Eigen::VectorXd& v, int n, const char* name, bool positive) {
  if (v.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": expected ", n, " entries, got ", v.size()));
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i]) || (positive && !(v[i] > 0.0))) {
      return absl::InvalidArgumentError(absl::StrCat(name, "[", i, "]: must be finite",
                                                     positive ? " and > 0" : "", ", got ", v[i]));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status PrbsOptions::Validate() const {
  const int n = static_cast<int>(center.size());
  if (n == 0) return absl::InvalidArgumentError("center: must have at least one input");
  FMPC_RETURN_IF_ERROR(CheckSized(center, n, "center", false));
  FMPC_RETURN_IF_ERROR(CheckSized(amplitude, n, "amplitude", true));
  FMPC_RETURN_IF_ERROR(CheckSized(constraints.u_min, n, "constraints.u_min", false));
  FMPC_RETURN_IF_ERROR(CheckSized(constraints.u_max, n, "constraints.u_max", false));
  FMPC_RETURN_IF_ERROR(CheckSized(constraints.du_max, n, "constraints.du_max", true));
  for (int i = 0; i < n; ++i) {
    if (!(constraints.u_min[i] < constraints.u_max[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat("constraints.u_min[", i, "]: must be < u_max"));
    }
  }
  if (!(min_amplitude_fraction >= 0.0 && min_amplitude_fraction <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_amplitude_fraction: must be in [0, 1], got ", min_amplitude_fraction));
  }
  if (min_hold < 1) {
    return absl::InvalidArgumentError(absl::StrCat("min_hold: must be >= 1, got ", min_hold));
  }
  if (max_hold < min_hold) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_hold: must be >= min_hold (", min_hold, "), got ", max_hold));
  }
  return absl::OkStatus();
}

absl::StatusOr<AmplitudeModulatedPrbs> AmplitudeModulatedPrbs::Create(const PrbsOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  return AmplitudeModulatedPrbs(options);
}

AmplitudeModulatedPrbs::AmplitudeModulatedPrbs(const PrbsOptions& options)
    : options_(options), rng_(options.seed) {
  const int n = static_cast<int>(options.center.size());
  u_ = options.center.cwiseMax(options.constraints.u_min).cwiseMin(options.constraints.u_max);
  target_ = u_;
  hold_left_.assign(n, 0);
  sign_.assign(n, 1);
  // Random initial phase, so that inputs do not all switch at sample 0.
  for (int i = 0; i < n; ++i) sign_[i] = Uniform01() < 0.5 ? 1 : -1;
}

double AmplitudeModulatedPrbs::Uniform01() {
  // 53 random bits → [0, 1): the same on every platform.
  return static_cast<double>(rng_() >> 11) * (1.0 / 9007199254740992.0);
}

Eigen::VectorXd AmplitudeModulatedPrbs::Next() {
  if (!started_) {
    started_ = true;
    return u_;
  }
  const InputConstraints& c = options_.constraints;
  for (int i = 0; i < u_.size(); ++i) {
    if (hold_left_[i] <= 0) {
      sign_[i] = -sign_[i];
      const double frac =
          options_.min_amplitude_fraction + (1.0 - options_.min_amplitude_fraction) * Uniform01();
      target_[i] = std::clamp(options_.center[i] + sign_[i] * frac * options_.amplitude[i],
                              c.u_min[i], c.u_max[i]);
      const int span = options_.max_hold - options_.min_hold + 1;
      hold_left_[i] = options_.min_hold + std::min(span - 1, static_cast<int>(Uniform01() * span));
    }
    --hold_left_[i];
    u_[i] += std::clamp(target_[i] - u_[i], -c.du_max[i], c.du_max[i]);
    u_[i] = std::clamp(u_[i], c.u_min[i], c.u_max[i]);
  }
  return u_;
}

Eigen::MatrixXd AmplitudeModulatedPrbs::Generate(int n) {
  Eigen::MatrixXd out(u_.size(), std::max(n, 0));
  for (int k = 0; k < n; ++k) out.col(k) = Next();
  return out;
}

}  // namespace fmpc
