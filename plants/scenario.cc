#include "plants/scenario.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/base/status_macros.h"

namespace fmpc {

namespace {

Eigen::VectorXd Vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(static_cast<int>(v.size()));
  int i = 0;
  for (double x : v) out[i++] = x;
  return out;
}

// The fields every scenario sets; output i is paired with input i for i < loops.
Scenario Basic(std::string name, std::string description, std::string plant, double duration,
               double sample_period, double noise_percent, uint64_t seed, int loops) {
  Scenario s;
  s.name = std::move(name);
  s.description = std::move(description);
  s.plant = std::move(plant);
  s.duration = duration;
  s.sample_period = sample_period;
  s.noise_percent = noise_percent;
  s.seed = seed;
  for (int i = 0; i < loops; ++i) {
    s.controlled_outputs.push_back(i);
    s.manipulated_inputs.push_back(i);
  }
  return s;
}

Scenario Cstr(std::string name, std::string description, double noise, uint64_t seed) {
  Scenario s = Basic(std::move(name), std::move(description), "cstr", 1500.0, 15.0, noise, seed, 1);
  s.initial_setpoint = Vec({0.505});
  s.disturbance_steps = {{0.0, 0, 1.05}};
  return s;
}

Scenario Column(std::string name, std::string description, double x_f_after, bool mimo,
                double noise) {
  Scenario s =
      Basic(std::move(name), std::move(description), "column", 400.0, 1.0, noise, 14, mimo ? 2 : 1);
  s.trims = {Trim{0, 0, 0.998}, Trim{1, 1, 0.001}};
  s.disturbance_steps = {{0.0, 0, x_f_after}};
  return s;
}

// An identification run of a SISO plant: APRBS of ±40 % on its input, holds of 3–30 samples,
// 2000 samples per disturbance value; `seed` seeds both the noise and the APRBS.
Scenario SisoIdentification(std::string name, std::string description, std::string plant, double ts,
                            double noise, uint64_t seed, std::vector<double> disturbances) {
  Scenario s =
      Basic(std::move(name), std::move(description), std::move(plant), 0.0, ts, noise, seed, 1);
  s.excitation = Excitation{Vec({40.0}), 0.2, 3, 30, seed, 0, std::move(disturbances), 2000 * ts};
  return s;
}

// Figs. 7-14 of the paper, in order.
std::vector<Scenario> FigureScenarios() {
  std::vector<Scenario> all;
  all.push_back(
      Cstr("fig7", "SISO CSTR regulation: A_i 1 -> 1.05 at t = 0, set point R = 0.505", 0.0, 7));
  all.push_back(Cstr("fig8", "fig7 with 8 % Gaussian measurement noise", 8.0, 8));
  Scenario fig9 =
      Basic("fig9", "MIMO jacketed CSTR regulation: C_Af 1 -> 1.05 (+5 %) at t = 0, 8 % noise",
            "jacketed_cstr", 10.0, 0.1, 8.0, 9, 2);
  fig9.disturbance_steps = {{0.0, 0, 1.05}};
  all.push_back(fig9);
  all.push_back(Column("fig10",
                       "column SISO (x_D <- L), x_F 0.3 -> 0.2: on-line tracking of predictors "
                       "built at x_F = 0.3",
                       0.2, false, 0.0));
  all.push_back(
      Column("fig11", "column SISO (x_D <- L) regulation: x_F 0.3 -> 0.2", 0.2, false, 0.0));
  all.push_back(
      Column("fig12", "column SISO (x_D <- L) regulation: x_F 0.3 -> 0.25", 0.25, false, 0.0));
  Scenario fig13 = Column("fig13",
                          "column SISO: x_F 0.3 -> 0.2, then set point x_D 0.998 -> 0.9975 at "
                          "t = 150 min",
                          0.2, false, 0.0);
  fig13.setpoint_steps = {{150.0, 0, 0.9975}};
  all.push_back(fig13);
  all.push_back(Column("fig14",
                       "column MIMO (x_D <- L, x_B <- V) regulation: x_F 0.3 -> 0.2, 2 % noise",
                       0.2, true, 2.0));
  return all;
}

// The open-loop runs that identification tools and tests draw their data from.
std::vector<Scenario> IdentificationScenarios() {
  std::vector<Scenario> all;
  Scenario cstr = Cstr("ident_cstr", "APRBS on T_i (+-12 K) at A_i = 1.0 and 1.05", 0.0, 21);
  cstr.disturbance_steps.clear();
  cstr.excitation = Excitation{Vec({12.0}), 0.2, 2, 12, 21, 0, {1.0, 1.05}, 2000 * 15.0};
  all.push_back(cstr);
  Scenario jacketed =
      Basic("ident_jacketed_cstr", "APRBS on q and q_c (+-8 L/min) at C_Af = 1.0 and 1.05",
            "jacketed_cstr", 0.0, 0.1, 0.0, 22, 2);
  jacketed.excitation = Excitation{Vec({8.0, 8.0}), 0.2, 3, 15, 22, 0, {1.0, 1.05}, 2000 * 0.1};
  all.push_back(jacketed);
  Scenario column =
      Column("ident_column", "APRBS on L and V (+-3 %) at x_F = 0.3 and 0.2", 0.3, true, 0.0);
  column.disturbance_steps.clear();
  column.excitation =
      Excitation{Vec({0.03 * 15128.0, 0.03 * 27610.0}), 0.2, 5, 30, 23, 0, {0.3, 0.2}, 1500.0};
  all.push_back(column);
  // Plants of a user's own: random steps of the one OP (±40 % around 50 %), 2000 samples at each
  // of two disturbance values. The heater at ambient 20 and 25 °C with 2 % noise on TI-201; the
  // saturating level (Wiener–Hammerstein) at inflow offset 0 and +1 V (where it pins at 10 V)
  // with 1 % noise on LI-301.
  all.push_back(SisoIdentification(
      "ident_heater", "APRBS on HIC-201.OP (+-40 %) at T_amb = 20 and 25 degC, 2 % noise", "heater",
      10.0, 2.0, 24, {20.0, 25.0}));
  all.push_back(SisoIdentification("ident_wiener_hammerstein",
                                   "APRBS on FV-301.OP (+-40 %) at d = 0 and 1 V, 1 % noise",
                                   "wiener_hammerstein", 5.0, 1.0, 26, {0.0, 1.0}));
  return all;
}

// The heater in closed loop: from 50 degC (OP 37.5 %) to the set point 60 degC, then the
// ambient rises 20 -> 25 degC; 2 % noise on TI-201 as in its identification run.
Scenario HeaterSetpoint() {
  Scenario s = Basic("heater_setpoint",
                     "heater: set point 50 -> 60 degC at t = 0, T_amb 20 -> 25 degC at 1500 s",
                     "heater", 3000.0, 10.0, 2.0, 25, 1);
  s.initial_input = Vec({37.5});
  s.setpoint_steps = {{0.0, 0, 60.0}};
  s.disturbance_steps = {{1500.0, 0, 25.0}};
  return s;
}

// Every scenario, in the order ScenarioNames() lists them.
std::vector<Scenario> AllScenarios() {
  std::vector<Scenario> all = FigureScenarios();
  for (Scenario& s : IdentificationScenarios()) all.push_back(std::move(s));
  all.push_back(HeaterSetpoint());
  // An identification run lasts as long as its excitation segment unless it says otherwise.
  for (Scenario& s : all) {
    if (s.excitation.has_value() && s.duration == 0.0) {
      s.duration = s.excitation->segment_duration;
    }
  }
  return all;
}

absl::Status CheckSteps(const std::vector<ScheduledStep>& steps, int n, const char* name) {
  for (size_t i = 0; i < steps.size(); ++i) {
    const ScheduledStep& st = steps[i];
    if (st.index < 0 || st.index >= n) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, "[", i, "].index: must be in [0, ", n, "), got ", st.index));
    }
    if (!std::isfinite(st.time) || st.time < 0.0 || !std::isfinite(st.value)) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, "[", i, "]: time must be >= 0 and values finite"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckIndices(const std::vector<int>& idx, int n, const char* name) {
  for (size_t i = 0; i < idx.size(); ++i) {
    if (idx[i] < 0 || idx[i] >= n) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, "[", i, "]: must be in [0, ", n, "), got ", idx[i]));
    }
  }
  return absl::OkStatus();
}

}  // namespace

int Scenario::samples() const { return static_cast<int>(std::lround(duration / sample_period)); }

absl::Status Scenario::Validate(const PlantModel& model) const {
  if (plant != model.name()) {
    return absl::InvalidArgumentError(absl::StrCat("plant: scenario ", name, " is for ", plant,
                                                   ", got model ", std::string(model.name())));
  }
  if (!(sample_period > 0.0) || !std::isfinite(sample_period)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sample_period: must be finite and > 0, got ", sample_period));
  }
  if (!(duration >= sample_period) || !std::isfinite(duration)) {
    return absl::InvalidArgumentError(
        absl::StrCat("duration: must be >= sample_period, got ", duration));
  }
  if (!(noise_percent >= 0.0) || !std::isfinite(noise_percent)) {
    return absl::InvalidArgumentError(
        absl::StrCat("noise_percent: must be finite and >= 0, got ", noise_percent));
  }
  if (initial_input.size() != 0 && initial_input.size() != model.nu()) {
    return absl::InvalidArgumentError(absl::StrCat("initial_input: expected ", model.nu(),
                                                   " entries, got ", initial_input.size()));
  }
  if (initial_disturbance.size() != 0 && initial_disturbance.size() != model.nd()) {
    return absl::InvalidArgumentError(absl::StrCat("initial_disturbance: expected ", model.nd(),
                                                   " entries, got ", initial_disturbance.size()));
  }
  if (initial_setpoint.size() != 0 && initial_setpoint.size() != model.ny()) {
    return absl::InvalidArgumentError(absl::StrCat("initial_setpoint: expected ", model.ny(),
                                                   " entries, got ", initial_setpoint.size()));
  }
  FMPC_RETURN_IF_ERROR(CheckSteps(disturbance_steps, model.nd(), "disturbance_steps"));
  FMPC_RETURN_IF_ERROR(CheckSteps(setpoint_steps, model.ny(), "setpoint_steps"));
  FMPC_RETURN_IF_ERROR(CheckIndices(controlled_outputs, model.ny(), "controlled_outputs"));
  FMPC_RETURN_IF_ERROR(CheckIndices(manipulated_inputs, model.nu(), "manipulated_inputs"));
  if (controlled_outputs.size() != manipulated_inputs.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("manipulated_inputs: must pair with controlled_outputs (",
                     controlled_outputs.size(), " entries), got ", manipulated_inputs.size()));
  }
  for (size_t i = 0; i < trims.size(); ++i) {
    const Trim& t = trims[i];
    if (t.input < 0 || t.input >= model.nu() || t.output < 0 || t.output >= model.ny() ||
        !std::isfinite(t.target)) {
      return absl::InvalidArgumentError(
          absl::StrCat("trims[", i, "]: input/output index out of range or target not finite"));
    }
    for (size_t j = 0; j < i; ++j) {
      if (trims[j].input == t.input || trims[j].output == t.output) {
        return absl::InvalidArgumentError(
            absl::StrCat("trims[", i, "]: input and output must differ from trims[", j, "]"));
      }
    }
  }
  if (excitation.has_value()) {
    const Excitation& e = *excitation;
    if (e.amplitude.size() != static_cast<int>(manipulated_inputs.size())) {
      return absl::InvalidArgumentError(
          absl::StrCat("excitation.amplitude: expected ", manipulated_inputs.size(),
                       " entries (one per manipulated input), got ", e.amplitude.size()));
    }
    if (e.disturbance_index < 0 || e.disturbance_index >= model.nd()) {
      return absl::InvalidArgumentError("excitation.disturbance_index: out of range");
    }
    if (e.disturbance_values.empty()) {
      return absl::InvalidArgumentError("excitation.disturbance_values: need at least one");
    }
    if (!(e.segment_duration >= sample_period)) {
      return absl::InvalidArgumentError("excitation.segment_duration: must be >= sample_period");
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Scenario> FindScenario(std::string_view name) {
  for (Scenario& s : AllScenarios()) {
    if (s.name == name) return std::move(s);
  }
  return absl::NotFoundError(absl::StrCat("scenario: unknown name \"", std::string(name),
                                          "\"; expected one of ",
                                          absl::StrJoin(ScenarioNames(), ", ")));
}

std::vector<std::string> ScenarioNames() {
  std::vector<std::string> names;
  for (const Scenario& s : AllScenarios()) names.push_back(s.name);
  return names;
}

Eigen::VectorXd ValueAt(const std::vector<ScheduledStep>& steps, const Eigen::VectorXd& initial,
                        double t) {
  Eigen::VectorXd v = initial;
  // Steps apply in time order; a small tolerance makes "from t" robust to k·Ts rounding.
  double applied_time = -HUGE_VAL;
  for (;;) {
    const ScheduledStep* next = nullptr;
    for (const ScheduledStep& s : steps) {
      if (s.time > applied_time && s.time <= t + 1e-9 * (1.0 + std::abs(t)) &&
          (next == nullptr || s.time < next->time)) {
        next = &s;
      }
    }
    if (next == nullptr) break;
    for (const ScheduledStep& s : steps) {
      if (s.time == next->time) v[s.index] = s.value;
    }
    applied_time = next->time;
  }
  return v;
}

double LastEventTime(const Scenario& s) {
  double t = 0.0;
  for (const ScheduledStep& st : s.disturbance_steps) t = std::max(t, st.time);
  for (const ScheduledStep& st : s.setpoint_steps) t = std::max(t, st.time);
  return t;
}

}  // namespace fmpc
