// A small, accurate SISO CSTR simulator and an amplitude-modulated PRBS, for tests and
// benchmarks that need identification data before the CVODES plants (plants/) exist.
//
// Plant (PLANTS.md §1, Economou, Morari & Palsson 1986): reversible exothermic A ⇌ R,
//   dA/dt = (A_i − A)/τ − k1·A + k−1·R
//   dR/dt = (R_i − R)/τ + k1·A − k−1·R
//   dT/dt = (T_i − T)/τ + 5·(k1·A − k−1·R)
// with k1 = C1·exp(−Q1/(R_g T)), k−1 = C−1·exp(−Q−1/(R_g T)). Output y = R [mol/L], input
// u = T_i [K], unmeasured disturbance A_i [mol/L]. Integration: classic RK4 with a fixed number
// of substeps per sample (zero-order hold on T_i), accurate to ~1e-10 at the default 30 substeps.
//
// Not thread-safe per object (it holds the state); objects are independent.
#ifndef FMPC_TESTING_CSTR_TEST_PLANT_H_
#define FMPC_TESTING_CSTR_TEST_PLANT_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/timeseries/scaling.h"

namespace fmpc::testing {

struct CstrState {
  double a = 0.4949;  // mol/L
  double r = 0.5051;  // mol/L
  double t = 429.53;  // K
};

class CstrTestPlant {
 public:
  static constexpr double kTs = 15.0;     // s, sample period
  static constexpr double kTiLo = 400.0;  // K, engineering range of the input
  static constexpr double kTiHi = 450.0;
  static constexpr double kRLo = 0.40;  // mol/L, engineering range of the output
  static constexpr double kRHi = 0.56;
  static constexpr EngineeringRange kOutputRange{kRLo, kRHi};
  static constexpr EngineeringRange kInputRange{kTiLo, kTiHi};

  explicit CstrTestPlant(double a_i = 1.0, int substeps = 30);

  // Brings the state to the steady state for inlet temperature t_i (K), by long integration.
  void SettleAt(double t_i);
  // One sample period with T_i held at t_i (K); returns the new output R (mol/L).
  double Step(double t_i);

  double output() const { return state_.r; }
  const CstrState& state() const { return state_; }
  void set_state(const CstrState& s) { state_ = s; }
  double a_i() const { return a_i_; }
  void set_a_i(double a_i) { a_i_ = a_i; }

 private:
  CstrState Derivative(const CstrState& s, double t_i) const;

  double a_i_;
  int substeps_;
  CstrState state_;
};

// Amplitude-modulated PRBS: levels uniform in [lo, hi], each held for a uniform random number
// of samples in [min_hold, max_hold], moved towards the new level at most max_rate per sample.
struct AprbsOptions {
  double lo = 405.0;
  double hi = 432.0;
  int min_hold = 2;
  int max_hold = 12;
  double max_rate = 5.0;  // per sample; <= 0 means no rate limit
  uint64_t seed = 1;
};
std::vector<double> Aprbs(int length, const AprbsOptions& options);

// An identification run: the plant settled at u[0], then driven by u; y[k] is the output measured
// after applying u[k-1] (y[0] the settled output), optionally with Gaussian noise of
// noise_fraction × (kRHi − kRLo). Returned as T × 1 matrices (y, u), engineering units.
struct CstrRun {
  Eigen::MatrixXd y;  // T × 1, mol/L
  Eigen::MatrixXd u;  // T × 1, K
};
CstrRun SimulateCstr(const std::vector<double>& u, double a_i, double noise_fraction = 0.0,
                     uint64_t noise_seed = 7);

// Scales a run into [0, 1] units with the plant's engineering ranges.
CstrRun ScaleCstrRun(const CstrRun& run);

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_CSTR_TEST_PLANT_H_
