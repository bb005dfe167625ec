// An electric heater (a plant of a user's own, not the paper's): first order plus dead time,
// the model of many temperature loops. Time unit: seconds.
//
//   dz_1/dt = (OP − z_1)·N/θ,   dz_i/dt = (z_{i−1} − z_i)·N/θ   (i = 2 … N)
//   dT/dt   = (T_amb + K·z_N − T)/τ
//
// The dead time θ is a chain of N equal first-order lags (the transport of heat from the
// element to the sensor): its step response starts after about θ and has the FOPDT's gain and
// time constant. Input u = HIC-201.OP (%), output y = TI-201 (°C), disturbance d = T_amb (°C,
// unmeasured). Defaults: K = 0.8 °C per %, τ = 120 s, θ = 30 s, N = 12, Ts = 10 s; at OP = 0 the
// outlet is at ambient (20 °C), at OP = 100 % 100 °C — the tag's range.
#ifndef FMPC_PLANTS_HEATER_H_
#define FMPC_PLANTS_HEATER_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "plants/internal/tagged_plant.h"
#include "plants/plant.h"

namespace fmpc {

struct HeaterParams {
  double gain = 0.8;        // °C per % OP
  double tau = 120.0;       // s
  double dead_time = 30.0;  // s
};

class HeaterModel final : public internal::TaggedPlant<HeaterModel, HeaterParams> {
 public:
  static constexpr int kTransportStages = 12;

  // "heater", in s. Nominal OP = 50 %, T_amb = 20 °C; OP ∈ [0, 100] %, |ΔOP| ≤ 100 % per
  // sample (no rate limit of its own); Ts = 10 s.
  explicit HeaterModel(const HeaterParams& params = {});
  // The named constants of parameter(), SetParameter().
  static const internal::ParameterTable<HeaterParams>& Parameters();

  absl::Status Rhs(const double* x, const double* u, const double* d,
                   double* xdot) const noexcept override;
  void Outputs(const double* x, const double* u, const double* d,
               double* y) const noexcept override;
  Eigen::VectorXd InitialGuess(const Eigen::VectorXd& u, const Eigen::VectorXd& d) const override;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_HEATER_H_
