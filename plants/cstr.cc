#include "plants/cstr.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace fmpc {

const internal::ParameterTable<CstrParams>& CstrModel::Parameters() {
  static const auto* table = new internal::ParameterTable<CstrParams>({
      {"c1", &CstrParams::c1, true},
      {"c_minus1", &CstrParams::c_minus1, true},
      {"q1", &CstrParams::q1, true},
      {"q_minus1", &CstrParams::q_minus1, true},
      {"r_gas", &CstrParams::r_gas, true},
      {"heat_rise", &CstrParams::heat_rise, false},
      {"tau", &CstrParams::tau, true},
      {"r_inlet", &CstrParams::r_inlet, false},
  });
  return *table;
}

CstrModel::CstrModel(const CstrParams& params)
    : TaggedPlant(
          params,
          {.name = "cstr",
           .time_unit = "s",
           .states = {{"A", "mol/L", 0.0, 1.2}, {"R", "mol/L", 0.0, 1.2}, {"T", "K", 380.0, 480.0}},
           .inputs = {{"T_i", "K", 400.0, 450.0}},
           .outputs = {{"R", "mol/L", 0.40, 0.56}},
           .disturbances = {{"A_i", "mol/L", 0.9, 1.1}},
           .nominal_input = Eigen::VectorXd::Constant(1, 427.0),
           .nominal_disturbance = Eigen::VectorXd::Constant(1, 1.0),
           .input_constraints = {Eigen::VectorXd::Constant(1, 400.0),
                                 Eigen::VectorXd::Constant(1, 450.0),
                                 Eigen::VectorXd::Constant(1, 5.0)},
           .default_sample_period = 15.0}) {}

absl::Status CstrModel::Rhs(const double* x, const double* u, const double* d,
                            double* xdot) const noexcept {
  if (!(x[2] > 1.0)) {
    return absl::OutOfRangeError(absl::StrCat("cstr: T must be > 1 K, got ", x[2]));
  }
  CstrRhs(params_, x, u, d, xdot);
  return absl::OkStatus();
}

void CstrModel::Outputs(const double* x, const double* /*u*/, const double* /*d*/,
                        double* y) const noexcept {
  y[0] = x[1];
}

Eigen::VectorXd CstrModel::InitialGuess(const Eigen::VectorXd& u, const Eigen::VectorXd& d) const {
  Eigen::VectorXd x(3);
  x << 0.5 * d[0], 0.5 * d[0], u[0] + 2.5;
  return x;
}

}  // namespace fmpc
