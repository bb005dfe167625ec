// First-order-plus-dead-time (FOPDT) models, identified from a step response, and the SIMC
// tuning rules (Skogestad 2003) that turn them into PI/PID settings.
//
//   G(s) = k · exp(−θ s) / (τ s + 1)
//
// Identification (IdentifyFopdt): the gain from the final value (the mean of the last
// `final_fraction` of the record), then the two-point method of Smith (1972) on the normalized
// response: τ = 1.5 (t63 − t28), θ = t63 − τ (θ clipped at 0), where t28 and t63 are the times at
// which the response first reaches 28.3 % and 63.2 % of its final change (linear interpolation
// between samples). Works for either sign of the gain. Options in, summary out.
//
// SIMC (SimcTuning), with closed-loop time constant τc (default τc = θ, "tight control"):
//   PI:  Kc = τ / (k (τc + θ)),  τI = min(τ, 4 (τc + θ))
//   PID: the PI settings above as a series-form PID with τD = θ/3 (the "improved SIMC" rule
//        of Grimholt & Skogestad for FOPDT plants), converted to the ideal form of pid.h:  Kc' = Kc
//        (1 + τD/τI), τI' = τI + τD, τD' = τI τD/(τI + τD).
// For a sampled loop the delay includes half a sample (zero-order hold): θ_eff = θ + Ts/2.
//
// Units: k in output units per input unit; τ, θ, τc, Ts in the plant's time unit.
#ifndef FMPC_CORE_PID_FOPDT_H_
#define FMPC_CORE_PID_FOPDT_H_

#include <Eigen/Core>
#include <string>

#include "absl/status/statusor.h"
#include "core/pid/pid.h"

namespace fmpc {

struct Fopdt {
  double gain = 1.0;
  double tau = 1.0;    // > 0
  double theta = 0.0;  // ≥ 0
  std::string ToString() const;
};

struct FopdtFitOptions {
  double final_fraction = 0.1;  // of the samples, in (0, 0.5]
  // The final change must exceed this multiple of the pre-step noise (or of 1e-12).
  double min_signal_to_noise = 5.0;
  absl::Status Validate() const;
};

struct FopdtFitSummary {
  enum class Termination {
    kConverged,   // fopdt usable
    kNoResponse,  // the output did not move measurably: fopdt not usable
    kUnsettled,   // the response never reached 63 %: fopdt not usable
  };
  Termination termination = Termination::kNoResponse;
  std::string message;
  Fopdt fopdt;
  double rms_error = 0.0;  // of the fitted step response against the data, output units
};

// t: sample times (increasing) with the step of size du applied at t_step; y: the response;
// y0: the output before the step. INVALID_ARGUMENT for sizes (< 5 samples, mismatch), NaN,
// du = 0 or non-increasing t.
absl::StatusOr<FopdtFitSummary> IdentifyFopdt(const Eigen::VectorXd& t, const Eigen::VectorXd& y,
                                              double t_step, double y0, double du,
                                              const FopdtFitOptions& options = {});

struct SimcOptions {
  enum class Type { kPi, kPid };
  Type type = Type::kPi;
  double tau_c = 0.0;  // closed-loop time constant; 0 = θ_eff (tight control)
  double ts = 0.0;     // sample period, adds Ts/2 to θ; 0 = continuous
  absl::Status Validate() const;
};

// INVALID_ARGUMENT for a non-finite or zero gain, τ ≤ 0, θ < 0, or τc = θ_eff = 0.
absl::StatusOr<PidTuning> SimcTuning(const Fopdt& model, const SimcOptions& options);

}  // namespace fmpc

#endif  // FMPC_CORE_PID_FOPDT_H_
