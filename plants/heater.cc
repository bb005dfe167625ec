#include "plants/heater.h"

#include "plants/internal/parameter_table.h"

namespace fmpc {

namespace {

std::vector<Tag> HeaterStates() {
  std::vector<Tag> states;
  for (int i = 1; i <= HeaterModel::kTransportStages; ++i) {
    states.push_back({"z" + std::to_string(i), "%", 0.0, 100.0});
  }
  states.push_back({"T", "degC", 0.0, 150.0});
  return states;
}

}  // namespace

const internal::ParameterTable<HeaterParams>& HeaterModel::Parameters() {
  static const auto* table = new internal::ParameterTable<HeaterParams>({
      {"gain", &HeaterParams::gain, false},
      {"tau", &HeaterParams::tau, true},
      {"dead_time", &HeaterParams::dead_time, true},
  });
  return *table;
}

HeaterModel::HeaterModel(const HeaterParams& params)
    : TaggedPlant(params, {.name = "heater",
                           .time_unit = "s",
                           .states = HeaterStates(),
                           .inputs = {{"HIC-201.OP", "%", 0.0, 100.0}},
                           .outputs = {{"TI-201", "degC", 20.0, 100.0}},
                           .disturbances = {{"T_amb", "degC", 10.0, 30.0}},
                           .nominal_input = Eigen::VectorXd::Constant(1, 50.0),
                           .nominal_disturbance = Eigen::VectorXd::Constant(1, 20.0),
                           // The rate limit is the valve's full stroke in one sample.
                           .input_constraints = {Eigen::VectorXd::Constant(1, 0.0),
                                                 Eigen::VectorXd::Constant(1, 100.0),
                                                 Eigen::VectorXd::Constant(1, 100.0)},
                           .default_sample_period = 10.0}) {}

absl::Status HeaterModel::Rhs(const double* x, const double* u, const double* d,
                              double* xdot) const noexcept {
  const double rate = kTransportStages / params_.dead_time;
  xdot[0] = (u[0] - x[0]) * rate;
  for (int i = 1; i < kTransportStages; ++i) xdot[i] = (x[i - 1] - x[i]) * rate;
  const double t = x[kTransportStages];
  xdot[kTransportStages] = (d[0] + params_.gain * x[kTransportStages - 1] - t) / params_.tau;
  return absl::OkStatus();
}

void HeaterModel::Outputs(const double* x, const double* /*u*/, const double* /*d*/,
                          double* y) const noexcept {
  y[0] = x[kTransportStages];
}

Eigen::VectorXd HeaterModel::InitialGuess(const Eigen::VectorXd& u,
                                          const Eigen::VectorXd& d) const {
  Eigen::VectorXd x(kTransportStages + 1);
  x.head(kTransportStages).setConstant(u[0]);
  x[kTransportStages] = d[0] + params_.gain * u[0];
  return x;
}

}  // namespace fmpc
