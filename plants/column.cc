#include "plants/column.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

#include "absl/strings/str_cat.h"
#include "plants/internal/methanol_water.h"
#include "plants/internal/parameter_table.h"

namespace fmpc {

namespace {

using internal::MethanolWater;
constexpr int kN = ColumnParams::kTrays;
constexpr int kFeed = ColumnParams::kFeedTray;
constexpr int kXd = ColumnParams::kStates - 1;

// Logit interpolation: high-purity profiles are nearly straight in ln(x/(1−x)).
double Logit(double x) { return std::log(x / (1.0 - x)); }
double Logistic(double s) { return 1.0 / (1.0 + std::exp(-s)); }

}  // namespace

const internal::ParameterTable<ColumnParams>& ColumnModel::Parameters() {
  using P = ColumnParams;
  static const auto* table = new internal::ParameterTable<P>({
      {"feed_flow", &P::feed_flow, true},
      {"feed_temperature", &P::feed_temperature, true},
      {"pressure", &P::pressure, true},
      {"murphree_efficiency", &P::murphree_efficiency, true},
      {"active_area", &P::active_area, true},
      {"weir_length", &P::weir_length, true},
      {"weir_height", &P::weir_height, true},
      {"francis_coefficient", &P::francis_coefficient, true},
      {"reboiler_holdup", &P::reboiler_holdup, true},
      {"condenser_holdup", &P::condenser_holdup, true},
  });
  return *table;
}

namespace {

// x_B, then M_n and x_n of every tray n, then x_D.
std::vector<Tag> ColumnStates() {
  std::vector<Tag> states = {{"x_B", "mol/mol", 0.0, 1.0}};
  for (int n = 1; n <= kN; ++n) {
    states.push_back({absl::StrCat("M_", n), "gmol", 0.0, 1.0e5});
    states.push_back({absl::StrCat("x_", n), "mol/mol", 0.0, 1.0});
  }
  states.push_back({"x_D", "mol/mol", 0.0, 1.0});
  return states;
}

Eigen::Vector2d NominalInput() {
  return {ColumnModel::kNominalReflux, ColumnModel::kNominalBoilup};
}

}  // namespace

ColumnModel::ColumnModel(const ColumnParams& params)
    : TaggedPlant(
          params,
          {.name = "column",
           .time_unit = "min",
           .states = ColumnStates(),
           .inputs = {{"L", "gmol/min", 0.7 * kNominalReflux, 1.3 * kNominalReflux},
                      {"V", "gmol/min", 0.7 * kNominalBoilup, 1.3 * kNominalBoilup}},
           .outputs = {{"x_D", "mol/mol", 0.99, 1.0}, {"x_B", "mol/mol", 0.0, 0.005}},
           .disturbances = {{"x_F", "mol/mol", 0.15, 0.35}},
           .nominal_input = NominalInput(),
           .nominal_disturbance = Eigen::VectorXd::Constant(1, 0.3),
           .input_constraints = {0.7 * NominalInput(), 1.3 * NominalInput(), 0.02 * NominalInput()},
           .default_sample_period = 1.0}) {}

JacobianStructure ColumnModel::jacobian_structure() const {
  return {JacobianStructure::Kind::kBanded, 3, 3};
}

double ColumnModel::WeirFlow(double m, double x) const {
  const double vm = MethanolWater::LiquidMolarVolume(std::clamp(x, 0.0, 1.0));
  const double how = m * vm / params_.active_area - params_.weir_height;
  if (how <= 0.0) return 0.0;
  // m³/s over the weir → gmol/min.
  return 60.0 / vm * params_.francis_coefficient * params_.weir_length * how * std::sqrt(how);
}

double ColumnModel::HoldupForFlow(double l, double x) const {
  const double vm = MethanolWater::LiquidMolarVolume(std::clamp(x, 0.0, 1.0));
  const double q = std::max(l, 0.0) * vm / 60.0;
  const double how =
      std::cbrt(std::pow(q / (params_.francis_coefficient * params_.weir_length), 2));
  return (params_.weir_height + how) * params_.active_area / vm;
}

namespace {

// The stage arrays of one evaluation: index 0 = reboiler, 1…38 = trays, 39 = the reflux
// entering tray 38. Fixed-size, so that the right-hand side allocates nothing.
struct Stages {
  std::array<double, kN + 2> xs{}, ys{}, temp{}, liq{}, vap{}, hl{}, hv{}, hold{};
};

// What leaves the column once the energy balances are closed, gmol/min.
struct ProductFlows {
  double bottoms = 0.0;
  double reflux = 0.0;  // actually returned (≤ V_38)
  double distillate = 0.0;
};

// The compositions and holdups of state x, checked against the model's domain.
absl::Status LoadStages(const double* x, double reboiler_holdup, Stages* s) {
  for (int i = 0; i < ColumnParams::kStates; ++i) {
    if (!std::isfinite(x[i])) return absl::InvalidArgumentError("column: non-finite state");
  }
  if (x[kXd] < -0.05 || x[kXd] > 1.05 || x[0] < -0.05 || x[0] > 1.05) {
    return absl::OutOfRangeError("column: x_D or x_B outside [−0.05, 1.05]");
  }
  s->xs[0] = x[0];
  s->hold[0] = reboiler_holdup;
  for (int n = 1; n <= kN; ++n) {
    s->hold[n] = x[2 * std::ptrdiff_t{n} - 1];
    s->xs[n] = x[2 * std::ptrdiff_t{n}];
    if (!(s->hold[n] > 1.0) || s->xs[n] < -0.05 || s->xs[n] > 1.05) {
      return absl::OutOfRangeError(absl::StrCat("column: tray ", n, " holdup ", s->hold[n],
                                                " or composition ", s->xs[n], " out of range"));
    }
  }
  return absl::OkStatus();
}

// Per stage: bubble-point temperature, Murphree vapour composition, both enthalpies and the
// liquid leaving over the weir.
void StageEquilibria(const ColumnModel& model, Stages* s) {
  const double e = model.params().murphree_efficiency;
  const double p = model.params().pressure;
  for (int n = 0; n <= kN; ++n) {
    double y_eq = 0.0;
    s->temp[n] = MethanolWater::BubblePoint(s->xs[n], p, &y_eq);
    const double xc = std::clamp(s->xs[n], 0.0, 1.0);
    s->ys[n] = n == 0 ? y_eq : s->ys[n - 1] + e * (y_eq - s->ys[n - 1]);
    s->hl[n] = MethanolWater::LiquidEnthalpy(xc, s->temp[n]);
    s->hv[n] = MethanolWater::VapourEnthalpy(std::clamp(s->ys[n], 0.0, 1.0), s->temp[n]);
    if (n > 0) s->liq[n] = model.WeirFlow(s->hold[n], s->xs[n]);
  }
}

// The vapour flows from the energy balances, bottom-up, for reflux u[0] and boil-up u[1]; the
// reflux is known only after V_38, but it enters only tray 38, whose balance uses the reflux
// actually returned.
ProductFlows BalanceFlows(const ColumnParams& params, const double* u, double h_feed, Stages* s) {
  ProductFlows f;
  // The sump cannot boil more than it receives (perfect level control keeps B ≥ 0).
  s->vap[0] = std::clamp(u[1], 0.0, s->liq[1]);
  f.bottoms = s->liq[1] - s->vap[0];
  f.reflux = std::max(u[0], 0.0);
  for (int n = 1; n <= kN; ++n) {
    const double feed = n == kFeed ? params.feed_flow : 0.0;
    const double l_above = n == kN ? f.reflux : s->liq[n + 1];
    const double num = feed * (h_feed - s->hl[n]) + l_above * (s->hl[n + 1] - s->hl[n]) +
                       s->vap[n - 1] * (s->hv[n - 1] - s->hl[n]);
    s->vap[n] = std::max(num / (s->hv[n] - s->hl[n]), 0.0);
  }
  if (f.reflux > s->vap[kN]) {
    // The accumulator would run dry: return all the condensate, D = 0. Recompute V_38 with
    // the reduced reflux (one fixed-point pass is exact: V_38 is affine in the reflux).
    const double a = (s->hl[kN + 1] - s->hl[kN]) / (s->hv[kN] - s->hl[kN]);
    const double v0 = s->vap[kN] - f.reflux * a;
    f.reflux = std::max(v0 / (1.0 - a), 0.0);
    s->vap[kN] = f.reflux;
  }
  f.distillate = s->vap[kN] - f.reflux;
  s->liq[kN + 1] = f.reflux;
  s->liq[0] = f.bottoms;
  return f;
}

// The component and total material balances of every stage.
void MaterialBalances(const ColumnParams& params, const Stages& s, double x_f, double x_d,
                      double* xdot) {
  xdot[0] = (s.liq[1] * (s.xs[1] - s.xs[0]) - s.vap[0] * (s.ys[0] - s.xs[0])) / s.hold[0];
  for (int n = 1; n <= kN; ++n) {
    const double feed = n == kFeed ? params.feed_flow : 0.0;
    xdot[2 * std::ptrdiff_t{n} - 1] = feed + s.liq[n + 1] + s.vap[n - 1] - s.liq[n] - s.vap[n];
    xdot[2 * std::ptrdiff_t{n}] =
        (s.liq[n + 1] * (s.xs[n + 1] - s.xs[n]) + s.vap[n - 1] * (s.ys[n - 1] - s.xs[n]) +
         feed * (x_f - s.xs[n]) - s.vap[n] * (s.ys[n] - s.xs[n])) /
        s.hold[n];
  }
  xdot[kXd] = s.vap[kN] * (s.ys[kN] - x_d) / params.condenser_holdup;
}

void FillProfile(const Stages& s, const ProductFlows& f, double x_d, double t_d,
                 ColumnProfile* prof) {
  prof->x.assign(s.xs.begin(), s.xs.begin() + kN + 1);
  prof->y.assign(s.ys.begin(), s.ys.begin() + kN + 1);
  prof->temperature.assign(s.temp.begin(), s.temp.begin() + kN + 1);
  prof->liquid.assign(s.liq.begin(), s.liq.begin() + kN + 1);
  prof->vapour.assign(s.vap.begin(), s.vap.begin() + kN + 1);
  prof->holdup.assign(s.hold.begin(), s.hold.begin() + kN + 1);
  prof->distillate = f.distillate;
  prof->bottoms = f.bottoms;
  prof->reflux = f.reflux;
  prof->x_d = x_d;
  prof->condenser_temperature = t_d;
}

}  // namespace

// One bottom-up pass over the stages: the vapour flows are a recursion through the energy
// balances that needs every stage's temperature and enthalpies first.
absl::Status ColumnModel::Evaluate(const double* x, const double* u, const double* d,
                                   ColumnProfile* prof, double* xdot) const noexcept {
  Stages s;
  if (absl::Status st = LoadStages(x, params_.reboiler_holdup, &s); !st.ok()) return st;
  StageEquilibria(*this, &s);
  const double x_d = x[kXd];
  const double x_f = d[0];
  const double t_d = MethanolWater::BubblePoint(x_d, params_.pressure, nullptr);
  s.xs[kN + 1] = x_d;
  s.hl[kN + 1] = MethanolWater::LiquidEnthalpy(std::clamp(x_d, 0.0, 1.0), t_d);
  const double h_feed =
      MethanolWater::LiquidEnthalpy(std::clamp(x_f, 0.0, 1.0), params_.feed_temperature);
  const ProductFlows flows = BalanceFlows(params_, u, h_feed, &s);
  if (xdot != nullptr) MaterialBalances(params_, s, x_f, x_d, xdot);
  if (prof != nullptr) FillProfile(s, flows, x_d, t_d, prof);
  return absl::OkStatus();
}

absl::Status ColumnModel::Rhs(const double* x, const double* u, const double* d,
                              double* xdot) const noexcept {
  return Evaluate(x, u, d, nullptr, xdot);
}

void ColumnModel::Outputs(const double* x, const double* /*u*/, const double* /*d*/,
                          double* y) const noexcept {
  y[0] = x[kXd];
  y[1] = x[0];
}

absl::StatusOr<ColumnProfile> ColumnModel::Profile(const Eigen::VectorXd& x,
                                                   const Eigen::VectorXd& u,
                                                   const Eigen::VectorXd& d) const {
  if (x.size() != nx()) {
    return absl::InvalidArgumentError(
        absl::StrCat("x: expected ", nx(), " entries, got ", x.size()));
  }
  absl::Status s = ValidateInputs(u, d);
  if (!s.ok()) return s;
  ColumnProfile prof;
  s = Evaluate(x.data(), u.data(), d.data(), &prof, nullptr);
  if (!s.ok()) return s;
  return prof;
}

Eigen::VectorXd ColumnModel::InitialGuess(const Eigen::VectorXd& u,
                                          const Eigen::VectorXd& d) const {
  // Compositions straight in logit between x_B ≈ 0.001 (stage 0), x_F (feed tray) and
  // x_D ≈ 0.998 (stage 39); holdups from the weir at constant molar overflow.
  const double x_f = std::clamp(d[0], 0.01, 0.99);
  Eigen::VectorXd x(nx());
  auto comp = [&](int n) {
    if (n <= kFeed) {
      return Logistic(Logit(0.001) + (Logit(x_f) - Logit(0.001)) * n / kFeed);
    }
    return Logistic(Logit(x_f) + (Logit(0.998) - Logit(x_f)) * (n - kFeed) / (kN + 1 - kFeed));
  };
  x[0] = comp(0);
  for (int n = 1; n <= kN; ++n) {
    const double xn = comp(n);
    const double l = n < kFeed + 1 ? u[0] + params_.feed_flow : u[0];
    x[2 * Eigen::Index{n} - 1] = HoldupForFlow(l, xn);
    x[2 * Eigen::Index{n}] = xn;
  }
  x[kXd] = comp(kN + 1);
  return x;
}

}  // namespace fmpc
