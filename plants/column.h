// High-purity methanol–water distillation column (the paper's Tables 1–2 and Appendix 2;
// PLANTS.md §3). Time unit: minutes; flows in gmol/min; holdups in gmol.
//
// Structure: reboiler (an equilibrium stage, stage 0), 38 trays numbered from the bottom (feed
// on tray 10), total condenser. 101.3 kPa throughout. Sump and accumulator levels are perfectly
// controlled: their holdups are constant and B = L_1 − V_0, D = V_38 − L (Appendix 2).
//
// Per tray n (Appendix 2): material balance dM_n/dt = F_n + L_{n+1} + V_{n−1} − L_n − V_n;
// component balance on methanol; energy balance with dh_n/dt = 0 (the paper's simplification),
// which makes the vapour flow algebraic:
//   V_n (H_n − h_n) = F_n (h_F − h_n) + L_{n+1} (h_{n+1} − h_n) + V_{n−1} (H_{n−1} − h_n);
// Francis-weir liquid hydraulics L_n = ρ_n · C_w · l_w · h_ow^1.5 with h_ow the clear liquid
// height over the weir; VLE with Wilson activity coefficients, tray temperature = bubble point
// of the tray liquid, Murphree vapour efficiency y_n = y_{n−1} + E (y*_n − y_{n−1}). The feed is
// liquid, subcooled at 330 K; the reflux is saturated liquid of composition x_D.
//
// State layout (78 states): x[0] = x_B (reboiler liquid), x[2n−1] = M_n and x[2n] = x_n for
// trays n = 1…38, x[77] = x_D (condenser). Inputs u = (L reflux, V boil-up from the reboiler),
// gmol/min. Disturbance d = (x_F). Outputs y = (x_D, x_B), mole fractions of methanol.
//
// Jacobian: tray n couples to trays n ± 1, so in this interleaved layout ∂f/∂x is banded with
// half-bandwidths 3 up to the weak long-range coupling of the vapour flows through the energy
// balance; jacobian_structure() reports the band and CVODES builds a banded difference
// quotient (the long-range terms only slow Newton a little; they never change the solution).
#ifndef FMPC_PLANTS_COLUMN_H_
#define FMPC_PLANTS_COLUMN_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "plants/internal/tagged_plant.h"
#include "plants/plant.h"

namespace fmpc {

struct ColumnParams {
  static constexpr int kTrays = 38;
  static constexpr int kFeedTray = 10;
  static constexpr int kStates = 2 * kTrays + 2;

  double feed_flow = 45000.0;         // F, gmol/min (Table 1)
  double feed_temperature = 330.0;    // K (Table 1), subcooled
  double pressure = 101.3;            // kPa
  double murphree_efficiency = 0.75;  // E on every tray (Table 1)
  // Tray hydraulics (chosen; docs/PLANTS.md): 3.2 m tower, weir length 0.75 D.
  double active_area = 6.1;           // m², tower area minus two downcomers
  double weir_length = 2.4;           // m
  double weir_height = 0.045;         // m
  double francis_coefficient = 1.84;  // m^0.5/s: Q[m³/s] = 1.84 l_w h_ow^1.5
  // Perfectly level-controlled holdups (chosen).
  double reboiler_holdup = 30000.0;   // gmol
  double condenser_holdup = 30000.0;  // gmol
};

// Every algebraic quantity of the column at one state: for the steady-state report, the
// Table 2 comparison and predictors that want tray data. Index n = 0 is the reboiler, n = 1…38
// the trays.
struct ColumnProfile {
  std::vector<double> x;            // liquid methanol fraction, n = 0…38
  std::vector<double> y;            // vapour leaving the stage, n = 0…38
  std::vector<double> temperature;  // K, n = 0…38
  std::vector<double> liquid;       // L_n leaving stage n (n = 1…38; [0] = B), gmol/min
  std::vector<double> vapour;       // V_n leaving stage n, gmol/min
  std::vector<double> holdup;       // M_n, gmol ([0] = reboiler)
  double distillate = 0.0;          // D, gmol/min
  double bottoms = 0.0;             // B, gmol/min
  double reflux = 0.0;              // reflux actually returned (≤ V_38), gmol/min
  double x_d = 0.0;
  double condenser_temperature = 0.0;  // K, bubble point of x_D
};

class ColumnModel final : public internal::TaggedPlant<ColumnModel, ColumnParams> {
 public:
  // "column", in min. Nominal L = 15 128 gmol/min (Table 1), V = kNominalBoilup (calibrated so
  // that D = 13 495 gmol/min at x_F = 0.3, docs/PLANTS.md), x_F = 0.3; inputs within ±30 % of
  // nominal, rate 2 % of nominal per sample (chosen, PLANTS.md §3); Ts = 1 min.
  explicit ColumnModel(const ColumnParams& params = {});
  // The named constants of parameter(), SetParameter().
  static const internal::ParameterTable<ColumnParams>& Parameters();

  JacobianStructure jacobian_structure() const override;
  absl::Status Rhs(const double* x, const double* u, const double* d,
                   double* xdot) const noexcept override;
  void Outputs(const double* x, const double* u, const double* d,
               double* y) const noexcept override;
  Eigen::VectorXd InitialGuess(const Eigen::VectorXd& u, const Eigen::VectorXd& d) const override;

  // Algebraic profile at state x (sizes checked: INVALID_ARGUMENT).
  absl::StatusOr<ColumnProfile> Profile(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                        const Eigen::VectorXd& d) const;
  // Francis-weir liquid flow leaving a tray with holdup m (gmol) and composition x.
  double WeirFlow(double m, double x) const;
  // The holdup at which the weir passes liquid flow l (inverse of WeirFlow).
  double HoldupForFlow(double l, double x) const;

  static constexpr double kNominalReflux = 15128.0;
  static constexpr double kNominalBoilup = 27610.0;

 private:
  // Fills the profile and, if xdot is non-null, the derivatives. Never throws.
  absl::Status Evaluate(const double* x, const double* u, const double* d, ColumnProfile* p,
                        double* xdot) const noexcept;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_COLUMN_H_
