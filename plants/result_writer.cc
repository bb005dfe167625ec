#include "plants/result_writer.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"

namespace fmpc {

namespace {

std::string Num(double v) {
  if (!std::isfinite(v)) return "null";
  return absl::StrFormat("%.10g", v);
}

nlohmann::ordered_json Object(const std::vector<Tag>& tags, const Eigen::VectorXd& v) {
  nlohmann::ordered_json out = nlohmann::ordered_json::object();
  for (size_t i = 0; i < tags.size(); ++i) out[tags[i].name] = v[static_cast<Eigen::Index>(i)];
  return out;
}

}  // namespace

absl::Status WriteTrajectoryCsv(const std::string& path, const Trajectory& tr,
                                const PlantModel& model) {
  std::ofstream f(path);
  if (!f) return absl::InternalError(absl::StrCat("cannot write ", path));
  std::vector<std::string> head = {"t"};
  for (const Tag& t : model.outputs()) {
    head.push_back(t.name);
    head.push_back(t.name + "_measured");
    head.push_back(t.name + "_setpoint");
  }
  for (const Tag& t : model.inputs()) head.push_back(t.name);
  for (const Tag& t : model.disturbances()) head.push_back(t.name);
  f << absl::StrJoin(head, ",") << "\n";
  for (int k = 0; k < tr.t.size(); ++k) {
    std::vector<std::string> row = {Num(tr.t[k])};
    for (int i = 0; i < model.ny(); ++i) {
      row.push_back(Num(tr.y_true(i, k)));
      row.push_back(Num(tr.y_measured(i, k)));
      row.push_back(Num(tr.setpoint(i, k)));
    }
    for (int i = 0; i < model.nu(); ++i) row.push_back(Num(tr.u(i, k)));
    for (int i = 0; i < model.nd(); ++i) row.push_back(Num(tr.d(i, k)));
    f << absl::StrJoin(row, ",") << "\n";
  }
  f.close();
  if (!f) return absl::InternalError(absl::StrCat("error writing ", path));
  return absl::OkStatus();
}

nlohmann::ordered_json MetricsJson(const ClosedLoopResult& r) {
  nlohmann::ordered_json outputs = nlohmann::ordered_json::array();
  for (const OutputMetrics& m : r.outputs) {
    const nlohmann::ordered_json settling =
        m.settling_time < 0.0 ? nlohmann::ordered_json() : nlohmann::ordered_json(m.settling_time);
    outputs.push_back({{"name", m.name},
                       {"iae", m.iae},
                       {"ise", m.ise},
                       {"itae", m.itae},
                       {"max_deviation", m.max_deviation},
                       {"settling_time", settling}});
  }
  nlohmann::ordered_json inputs = nlohmann::ordered_json::array();
  for (const InputMetrics& m : r.inputs) {
    inputs.push_back(
        {{"name", m.name}, {"travel", m.travel}, {"clamped_samples", m.clamped_samples}});
  }
  return {{"scenario", r.scenario},
          {"controller", r.controller},
          {"tuning", r.tuning},
          {"outputs", std::move(outputs)},
          {"inputs", std::move(inputs)},
          {"controller_seconds", r.controller_seconds},
          {"plant_seconds", r.plant_seconds}};
}

nlohmann::ordered_json ColumnSteadyStateJson(const ColumnProfile& p) {
  nlohmann::ordered_json trays = nlohmann::ordered_json::array();
  for (size_t n = 1; n < p.x.size(); ++n) {
    trays.push_back({{"tray", n},
                     {"x", p.x[n]},
                     {"y", p.y[n]},
                     {"T_C", p.temperature[n] - 273.15},
                     {"L", p.liquid[n]},
                     {"V", p.vapour[n]}});
  }
  return {{"x_D", p.x_d}, {"x_B", p.x[0]}, {"trays", std::move(trays)}};
}

nlohmann::ordered_json SteadyStateJson(const PlantModel& model, const Eigen::VectorXd& u,
                                       const Eigen::VectorXd& d, const SteadyStateSummary& ss) {
  return {{"plant", std::string(model.name())},
          {"states", Object(model.states(), ss.x)},
          {"outputs", Object(model.outputs(), ss.y)},
          {"inputs", Object(model.inputs(), u)},
          {"disturbances", Object(model.disturbances(), d)}};
}

std::string JsonLine(const nlohmann::ordered_json& json) {
  return json.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

}  // namespace fmpc
