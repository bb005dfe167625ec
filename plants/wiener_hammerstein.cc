#include "plants/wiener_hammerstein.h"

#include <algorithm>
#include <cmath>

#include "plants/internal/parameter_table.h"

namespace fmpc {

const internal::ParameterTable<WienerHammersteinParams>& WienerHammersteinModel::Parameters() {
  static const auto* table = new internal::ParameterTable<WienerHammersteinParams>({
      {"tau_in", &WienerHammersteinParams::tau_in, true},
      {"gain", &WienerHammersteinParams::gain, true},
      {"shape", &WienerHammersteinParams::shape, true},
      {"tau_out", &WienerHammersteinParams::tau_out, true},
      {"top", &WienerHammersteinParams::top, true},
  });
  return *table;
}

WienerHammersteinModel::WienerHammersteinModel(const WienerHammersteinParams& params)
    : TaggedPlant(params, {.name = "wiener_hammerstein",
                           .time_unit = "s",
                           .states = {{"z", "%", 0.0, 100.0}, {"h", "V", 0.0, 15.0}},
                           .inputs = {{"FV-301.OP", "%", 0.0, 100.0}},
                           .outputs = {{"LI-301", "V", 0.0, 10.0}},
                           .disturbances = {{"d", "V", -2.0, 2.0}},
                           .nominal_input = Eigen::VectorXd::Constant(1, 50.0),
                           .nominal_disturbance = Eigen::VectorXd::Zero(1),
                           .input_constraints = {Eigen::VectorXd::Constant(1, 0.0),
                                                 Eigen::VectorXd::Constant(1, 100.0),
                                                 Eigen::VectorXd::Constant(1, 100.0)},
                           .default_sample_period = 5.0}) {}

double WienerHammersteinModel::Characteristic(double z, double d) const {
  return params_.gain * std::tanh(z / params_.shape) + d;
}

absl::Status WienerHammersteinModel::Rhs(const double* x, const double* u, const double* d,
                                         double* xdot) const noexcept {
  xdot[0] = (u[0] - x[0]) / params_.tau_in;
  xdot[1] = (Characteristic(x[0], d[0]) - x[1]) / params_.tau_out;
  return absl::OkStatus();
}

void WienerHammersteinModel::Outputs(const double* x, const double* /*u*/, const double* /*d*/,
                                     double* y) const noexcept {
  y[0] = std::min(x[1], params_.top);
}

Eigen::VectorXd WienerHammersteinModel::InitialGuess(const Eigen::VectorXd& u,
                                                     const Eigen::VectorXd& d) const {
  Eigen::VectorXd x(2);
  x << u[0], Characteristic(u[0], d[0]);
  return x;
}

}  // namespace fmpc
