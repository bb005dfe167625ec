// PID and PI controllers in velocity (incremental) form, for one loop (one output, one input).
//
//   e_k   = r_k − y_k
//   D_k   = Tf/(Tf + Ts) · D_{k−1} + τD/(Tf + Ts) · (y_k − y_{k−1}),  Tf = τD / N
//           (a first-order filtered derivative of the measurement, backward Euler; no
//            derivative kick on set-point steps)
//   Δu_k  = Kc · [(e_k − e_{k−1}) + Ts/τI · e_k] − Kc · (D_k − D_{k−1})
//   u_k   = clamp(u_{k−1} + Δu_k, rate limit, bounds)
//
// This is the ideal (parallel, ISA) form with the set-point weight 1 on the proportional term.
// Anti-windup is structural: the controller integrates from the input actually applied
// (u_{k−1} after clamping, or whatever the caller reports through TrackAppliedInput), so
// nothing winds up while the input sits at a bound and the output leaves the bound as soon as
// the error changes sign. The sign of Kc carries the action: Kc < 0 for a plant with a negative
// gain. τD = 0 gives a PI controller.
//
// Units: Kc in input units per output unit; τI, τD, Ts in the plant's time unit.
// Thread-safety: none; one controller per loop.
#ifndef FMPC_CORE_PID_PID_H_
#define FMPC_CORE_PID_PID_H_

#include <string>

#include "absl/status/statusor.h"

namespace fmpc {

struct PidTuning {
  double kc = 1.0;
  double tau_i = 1.0;               // > 0
  double tau_d = 0.0;               // ≥ 0; 0 = PI
  double derivative_filter = 10.0;  // N: the filter time constant is τD / N, N > 0

  bool is_pi() const { return tau_d == 0.0; }
  // "Kc=…, tauI=…, tauD=…, N=…" for printing with every result.
  std::string ToString() const;
  absl::Status Validate() const;
};

struct PidOptions {
  PidTuning tuning;
  double ts = 1.0;  // sample period, > 0
  double u_min = -1e300;
  double u_max = 1e300;
  double du_max = 1e300;  // per sample, > 0

  absl::Status Validate() const;
};

class PidController {
 public:
  // INVALID_ARGUMENT for bad options (the message names the field).
  static absl::StatusOr<PidController> Create(const PidOptions& options);

  // Starts bumplessly at input u0 with the measurement y0 and set point r0.
  void Reset(double u0, double y0, double r0);
  // The next input for set point r and measurement y. INVALID_ARGUMENT for non-finite values.
  absl::StatusOr<double> Update(double r, double y);
  // Tells the controller which input was really applied last (another clamp, a manual move).
  void TrackAppliedInput(double u) { u_ = u; }

  double input() const { return u_; }
  const PidOptions& options() const { return options_; }

 private:
  explicit PidController(const PidOptions& options) : options_(options) {}

  PidOptions options_;
  double u_ = 0.0;
  double e_prev_ = 0.0;
  double y_prev_ = 0.0;
  double d_prev_ = 0.0;
};

}  // namespace fmpc

#endif  // FMPC_CORE_PID_PID_H_
