#include "plants/jacketed_cstr.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "plants/internal/parameter_table.h"

namespace fmpc {

const internal::ParameterTable<JacketedCstrParams>& JacketedCstrModel::Parameters() {
  using P = JacketedCstrParams;
  static const auto* table = new internal::ParameterTable<P>({
      {"volume", &P::volume, true},
      {"k0", &P::k0, true},
      {"e_over_r", &P::e_over_r, true},
      {"minus_dh", &P::minus_dh, false},
      {"rho", &P::rho, true},
      {"cp", &P::cp, true},
      {"rho_c", &P::rho_c, true},
      {"cp_c", &P::cp_c, true},
      {"ha", &P::ha, true},
      {"coolant_inlet_t", &P::coolant_inlet_t, true},
  });
  return *table;
}

JacketedCstrModel::JacketedCstrModel(const JacketedCstrParams& params)
    : TaggedPlant(params,
                  {.name = "jacketed_cstr",
                   .time_unit = "min",
                   .states = {{"C_A", "mol/L", 0.0, 1.0}, {"T", "K", 300.0, 550.0}},
                   .inputs = {{"q", "L/min", 80.0, 120.0}, {"q_c", "L/min", 85.0, 115.0}},
                   .outputs = {{"C_A", "mol/L", 0.05, 0.15}, {"T", "K", 425.0, 455.0}},
                   .disturbances = {{"C_Af", "mol/L", 0.9, 1.1}, {"T_f", "K", 340.0, 360.0}},
                   .nominal_input = Eigen::Vector2d(100.0, 103.41),
                   .nominal_disturbance = Eigen::Vector2d(1.0, 350.0),
                   .input_constraints = {Eigen::Vector2d(80.0, 85.0), Eigen::Vector2d(120.0, 115.0),
                                         Eigen::VectorXd::Constant(2, 2.0)},
                   .default_sample_period = 0.1}) {}

absl::Status JacketedCstrModel::Rhs(const double* x, const double* u, const double* d,
                                    double* xdot) const noexcept {
  if (!(x[1] > 1.0)) {
    return absl::OutOfRangeError(absl::StrCat("jacketed_cstr: T must be > 1 K, got ", x[1]));
  }
  if (!(u[1] > 0.0)) {
    return absl::InvalidArgumentError(absl::StrCat("jacketed_cstr: q_c must be > 0, got ", u[1]));
  }
  JacketedCstrRhs(params_, x, u, d, xdot);
  return absl::OkStatus();
}

void JacketedCstrModel::Outputs(const double* x, const double* /*u*/, const double* /*d*/,
                                double* y) const noexcept {
  y[0] = x[0];
  y[1] = x[1];
}

Eigen::VectorXd JacketedCstrModel::InitialGuess(const Eigen::VectorXd& /*u*/,
                                                const Eigen::VectorXd& d) const {
  Eigen::VectorXd x(2);
  x << 0.1 * d[0], 438.5;
  return x;
}

}  // namespace fmpc
