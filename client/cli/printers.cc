#include "client/cli/printers.h"

#include <cmath>
#include <cstdint>
#include <iostream>
#include <map>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/cli/cli.h"
#include "client/table.h"
#include "client/timestamp.h"

namespace fmpc::cli {
namespace {

// "0.0123 (1.2 %)": an RMSE in engineering units with its share of the span.
std::string Rmse(double v, double pct) {
  if (std::isnan(v)) return "-";
  if (std::isinf(v)) return "diverged";
  return absl::StrFormat("%.4g (%.3g %%)", v, pct);
}

void AddScoreRows(const std::string& name, const fmpc::v1::PredictorScore& score, Table* t) {
  for (const fmpc::v1::PredictionErrors& e : score.outputs()) {
    auto pct = [&e](double v) { return e.span() > 0.0 ? 100.0 * v / e.span() : 0.0; };
    t->AddRow({name, e.tag(), Rmse(e.one_step(), pct(e.one_step())),
               Rmse(e.horizon(), pct(e.horizon())), Rmse(e.free_run(), pct(e.free_run()))});
  }
}

}  // namespace

void PrintAligned(const fmpc::v1::QueryResponse& r) {
  std::vector<std::string> header = {"TIME"};
  std::map<int64_t, std::vector<std::string>> rows;
  for (int i = 0; i < r.series_size(); ++i) {
    header.push_back(r.series(i).tag());
    for (const auto& p : r.series(i).points()) {
      std::vector<std::string>& row = rows[p.timestamp_us()];
      row.resize(static_cast<std::size_t>(r.series_size()));
      row[static_cast<std::size_t>(i)] =
          p.quality() == fmpc::v1::QUALITY_GOOD
              ? Num(p.value())
              : absl::StrCat(Num(p.value()), " ", fmpc::v1::Quality_Name(p.quality()).substr(8));
    }
  }
  Table t(header);
  for (auto& [time, cells] : rows) {
    cells.insert(cells.begin(), FormatTimestampUs(time));
    t.AddRow(cells);
  }
  t.Print(std::cout);
}

void PrintMoves(const fmpc::v1::ListMovesResponse& r) {
  Table t({"TIME", "VERSION", "SET POINTS", "MOVE", "RUNG", "STATUS", "CALLER"});
  for (int i = r.moves_size() - 1; i >= 0; --i) {
    const fmpc::v1::MoveRecord& m = r.moves(i);
    std::vector<std::string> set_points, move;
    for (const auto& x : m.set_points()) {
      set_points.push_back(absl::StrCat(x.tag(), "=", Num(x.value())));
    }
    for (const auto& x : m.response().move()) {
      move.push_back(absl::StrCat(x.tag(), "=", Num(x.value())));
    }
    t.AddRow({FormatTimestampUs(m.time_us()), absl::StrCat(m.response().rule_set_version()),
              absl::StrJoin(set_points, " "), absl::StrJoin(move, " "),
              fmpc::v1::FallbackRung_Name(m.response().summary().rung()).substr(14),
              fmpc::v1::SolverStatus_Name(m.response().summary().status()).substr(14), m.caller()});
  }
  t.Print(std::cout);
}

void PrintModels(const std::vector<const fmpc::v1::Model*>& models) {
  Table t({"NAME", "OUTPUTS", "INPUTS", "TS_S", "N", "M", "MODE", "PREDICTOR", "ACTIVE"});
  for (const auto* m : models) {
    std::vector<std::string> outs, ins;
    for (const auto& x : m->spec().outputs()) outs.push_back(x.tag());
    for (const auto& x : m->spec().inputs()) ins.push_back(x.tag());
    t.AddRow({m->spec().name(), absl::StrJoin(outs, ","), absl::StrJoin(ins, ","),
              Num(m->spec().sample_period_s()), absl::StrCat(m->spec().output_order()),
              absl::StrCat(m->spec().input_order()),
              fmpc::v1::SimilarityMode_Name(m->spec().fractal().mode()),
              fmpc::v1::PredictorVariant_Name(m->spec().predictor()),
              absl::StrCat(m->active_rule_set_version())});
  }
  t.Print(std::cout);
}

void PrintOrdersChoice(const fmpc::v1::OrdersChoice& c) {
  std::vector<std::string> dead;
  for (const auto& d : c.dead_times()) {
    dead.push_back(absl::StrCat(d.tag(), " ", d.samples(), " samples"));
  }
  std::cout << "orders chosen from " << c.samples_read() << " samples (fit on " << c.fit_rows()
            << " grid rows, scored on the newest " << c.holdout_rows()
            << "); dead time: " << absl::StrJoin(dead, ", ") << "\n";
  auto pct = [](double v) {
    return std::isinf(v) ? std::string("diverged") : absl::StrFormat("%.3g", v);
  };
  Table t({"N", "M", absl::StrCat(c.horizon(), "-STEP_%"), "FREE_RUN_%"});
  for (const auto& x : c.candidates()) {
    t.AddRow({absl::StrCat(x.output_order()), absl::StrCat(x.input_order()), pct(x.horizon_pct()),
              pct(x.free_run_pct())});
  }
  t.Print(std::cout);
}

void PrintValidation(const fmpc::v1::ValidationReport& v) {
  if (!v.validated()) {
    std::cout << (v.note().empty() ? "not validated" : v.note()) << "\n";
    return;
  }
  std::cout << "validation: " << v.fit_rows() << " rows fitted, " << v.holdout_rows()
            << " held out from " << Time(v.holdout_from_us()) << "\n";
  if (!v.note().empty()) std::cout << v.note() << "\n";
  Table t({"PREDICTOR", "OUTPUT", "1-STEP", absl::StrCat(v.horizon(), "-STEP"), "FREE RUN"});
  AddScoreRows("new version", v.model(), &t);
  AddScoreRows("ARX", v.arx(), &t);
  if (v.has_active()) AddScoreRows(absl::StrCat("active v", v.active_version()), v.active(), &t);
  const fmpc::v1::PredictionErrors& w = v.model().worst_percent_of_span();
  const fmpc::v1::PredictionErrors& a = v.arx().worst_percent_of_span();
  t.AddRow(
      {"new version", "worst, % of span", Num(w.one_step()), Num(w.horizon()), Num(w.free_run())});
  t.AddRow({"ARX", "worst, % of span", Num(a.one_step()), Num(a.horizon()), Num(a.free_run())});
  t.Print(std::cout);
  std::cout << (v.gate_passed() ? "gate: passed"
                                : absl::StrCat("gate: refused (", v.gate_reason(), ")"))
            << "\n";
}

void PrintStats(const fmpc::v1::BuildStatistics& s) {
  Table t({"FIELD", "VALUE"});
  t.AddRow({"version", absl::StrCat(s.rule_set_version())});
  t.AddRow({"mode", fmpc::v1::SimilarityMode_Name(s.mode())});
  t.AddRow({"raw rules |R1|", absl::StrCat(s.raw_rule_count())});
  t.AddRow({"incremental rules |R2|", absl::StrCat(s.incremental_rule_count())});
  t.AddRow({"fractal rules |S|", absl::StrCat(s.fractal_rule_count())});
  t.AddRow({"quiescent in S", absl::StrCat(s.quiescent_rule_count())});
  t.AddRow({"fractal dimension D", Num(s.fractal_dimension())});
  t.AddRow({"R blob / memory bytes", absl::StrCat(s.r_blob_bytes(), " / ", s.r_memory_bytes())});
  t.AddRow({"S blob / memory bytes", absl::StrCat(s.s_blob_bytes(), " / ", s.s_memory_bytes())});
  t.AddRow({"samples used / segments", absl::StrCat(s.samples_used(), " / ", s.segments())});
  t.AddRow({"build seconds", Num(s.build_seconds())});
  t.AddRow({"activated", s.activated() ? "yes" : "no"});
  t.Print(std::cout);
  if (!s.activation_note().empty()) std::cout << s.activation_note() << "\n";
  if (s.has_validation()) PrintValidation(s.validation());
}

}  // namespace fmpc::cli
