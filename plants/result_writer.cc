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

std::string Object(const std::vector<Tag>& tags, const Eigen::VectorXd& v) {
  std::vector<std::string> parts;
  for (size_t i = 0; i < tags.size(); ++i) {
    parts.push_back(absl::StrCat(JsonString(tags[i].name), ": ", Num(v[static_cast<int>(i)])));
  }
  return absl::StrCat("{", absl::StrJoin(parts, ", "), "}");
}

}  // namespace

std::string JsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          out += absl::StrFormat("\\u%04x", static_cast<unsigned char>(c));
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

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

std::string MetricsJson(const ClosedLoopResult& r, const std::string& extra) {
  std::vector<std::string> outs, ins;
  for (const OutputMetrics& m : r.outputs) {
    outs.push_back(absl::StrCat(
        "{\"name\": ", JsonString(m.name), ", \"iae\": ", Num(m.iae), ", \"ise\": ", Num(m.ise),
        ", \"itae\": ", Num(m.itae), ", \"max_deviation\": ", Num(m.max_deviation),
        ", \"settling_time\": ", m.settling_time < 0.0 ? "null" : Num(m.settling_time), "}"));
  }
  for (const InputMetrics& m : r.inputs) {
    ins.push_back(absl::StrCat("{\"name\": ", JsonString(m.name), ", \"travel\": ", Num(m.travel),
                               ", \"clamped_samples\": ", m.clamped_samples, "}"));
  }
  return absl::StrCat(
      "{\"scenario\": ", JsonString(r.scenario), ", \"controller\": ", JsonString(r.controller),
      ", \"tuning\": ", JsonString(r.tuning), ", \"outputs\": [", absl::StrJoin(outs, ", "),
      "], \"inputs\": [", absl::StrJoin(ins, ", "),
      "], \"controller_seconds\": ", Num(r.controller_seconds),
      ", \"plant_seconds\": ", Num(r.plant_seconds), extra.empty() ? "" : ", ", extra, "}");
}

std::string ColumnSteadyStateJson(const ColumnProfile& p) {
  std::vector<std::string> trays;
  for (size_t n = 1; n < p.x.size(); ++n) {
    trays.push_back(
        absl::StrCat("{\"tray\": ", n, ", \"x\": ", Num(p.x[n]), ", \"y\": ", Num(p.y[n]),
                     ", \"T_C\": ", Num(p.temperature[n] - 273.15), ", \"L\": ", Num(p.liquid[n]),
                     ", \"V\": ", Num(p.vapour[n]), "}"));
  }
  return absl::StrCat("{\"x_D\": ", Num(p.x_d), ", \"x_B\": ", Num(p.x[0]), ", \"trays\": [",
                      absl::StrJoin(trays, ", "), "]}");
}

std::string SteadyStateJson(const PlantModel& model, const Eigen::VectorXd& u,
                            const Eigen::VectorXd& d, const SteadyStateSummary& ss) {
  return absl::StrCat("{\"plant\": ", JsonString(std::string(model.name())),
                      ", \"states\": ", Object(model.states(), ss.x),
                      ", \"outputs\": ", Object(model.outputs(), ss.y),
                      ", \"inputs\": ", Object(model.inputs(), u),
                      ", \"disturbances\": ", Object(model.disturbances(), d), "}");
}

}  // namespace fmpc
