// fmpc: the admin CLI of fmpc-server. Tables for people, --json for scripts; on error the
// server's status code and message on stderr and exit code 1 (2 for a bad command line).
//
//   fmpc health
//   fmpc model create --spec cstr.toml | --name N --output TAG:LO:HI --input TAG:LO:HI --ts S
//   fmpc model list | show NAME | delete NAME | reset NAME
//   fmpc moves MODEL [--last N]
//   fmpc rules rebuild MODEL [--from T --to T] [--mode joint|outputs] [--no-activate] [--force]
//   fmpc rules list MODEL | activate MODEL VERSION | rollback MODEL | stats MODEL [VERSION]
//   fmpc ingest --csv FILE [--batch N] [--keep-first] [--time-unit U] [--tz Z] [--quality-codes C]
//   fmpc query TAG... [--from T --to T --limit N] | fmpc tags [PREFIX]
//   fmpc predict MODEL --horizon N --input TAG=V[,V...]... | --plan-file F [--window-file F]
//   fmpc move MODEL --setpoint TAG=V... [--window-file F]
//   fmpc loop MODEL [--setpoint TAG=V...]   (LoopSample lines in, LoopAnswer lines out)
// Connection: --server/$FMPC_SERVER, --token/$FMPC_TOKEN, --ca-cert/$FMPC_CA_CERT (see
// client/connection.h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <google/protobuf/util/json_util.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "absl/strings/str_split.h"
#include "client/connection.h"
#include "client/csv_samples.h"
#include "client/dcs_bridge.h"
#include "client/historian_import.h"
#include "client/model_spec_file.h"
#include "client/progress_bar.h"
#include "client/table.h"
#include "client/timestamp.h"
#include "core/base/status_macros.h"
#include "fmpc/version.h"

namespace fmpc {
namespace {

struct Globals {
  ClientOptions client;
  bool json = false;
  int timeout_s = 30;
};

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "fmpc: %s: %s\n", absl::StatusCodeToString(status.code()).c_str(),
               std::string(status.message()).c_str());
  return 1;
}

void PrintJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;
  std::string out;
  (void)google::protobuf::util::MessageToJsonString(message, &out, options);
  std::cout << out;
}

std::string Num(double v) { return absl::StrFormat("%.6g", v); }
std::string Time(int64_t us) { return us == 0 ? "-" : FormatTimestampUs(us); }

// "TAG=V[,V...]" → (tag, values).
absl::StatusOr<std::pair<std::string, std::vector<double>>> ParseTagValues(const std::string& text,
                                                                           const char* flag) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0) {
    return absl::InvalidArgumentError(absl::StrCat(flag, ": expected TAG=V[,V...], got '", text, "'"));
  }
  std::vector<double> values;
  for (absl::string_view part : absl::StrSplit(text.substr(eq + 1), ',')) {
    double v = 0.0;
    if (!absl::SimpleAtod(part, &v)) {
      return absl::InvalidArgumentError(
          absl::StrCat(flag, ": '", part, "' is not a number in '", text, "'"));
    }
    values.push_back(v);
  }
  return std::make_pair(text.substr(0, eq), values);
}

// A columns file (client/csv_samples.h, ReadCsvColumns); `flag` names it in errors.
absl::StatusOr<CsvColumns> ReadColumnsFile(const std::string& path, const char* flag) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(flag, ": cannot read '", path, "'"));
  return ReadCsvColumns(&in, path);
}

void AddTagValues(const CsvColumns& columns,
                  google::protobuf::RepeatedPtrField<fmpc::v1::TagValues>* out) {
  for (std::size_t j = 0; j < columns.tags.size(); ++j) {
    fmpc::v1::TagValues* tv = out->Add();
    tv->set_tag(columns.tags[j]);
    for (double v : columns.values[j]) tv->add_values(v);
  }
}

absl::StatusOr<fmpc::v1::Window> WindowFromFile(const std::string& path) {
  FMPC_ASSIGN_OR_RETURN(CsvColumns columns, ReadColumnsFile(path, "--window-file"));
  fmpc::v1::Window window;
  AddTagValues(columns, window.mutable_series());
  window.set_end_timestamp_us(columns.last_timestamp_us.value_or(0));
  return window;
}

// Several tags side by side, one row per timestamp of any of them; a cell that is not GOOD says
// its quality, a tag without a sample at that time is blank.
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

// The audit trail, oldest first (the server answers newest first).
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
              fmpc::v1::SolverStatus_Name(m.response().summary().status()).substr(14),
              m.caller()});
  }
  t.Print(std::cout);
}

class Cli {
 public:
  explicit Cli(const Globals& g) : g_(g) {}

  absl::Status Connect() {
    ClientOptions options = g_.client;
    options.ApplyEnvironment();
    options.default_timeout = std::chrono::seconds(g_.timeout_s);
    absl::StatusOr<std::unique_ptr<Connection>> c = Connection::Connect(options);
    if (!c.ok()) return c.status();
    connection_ = *std::move(c);
    return absl::OkStatus();
  }
  const Connection& c() const { return *connection_; }
  bool json() const { return g_.json; }

 private:
  const Globals& g_;
  std::unique_ptr<Connection> connection_;
};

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

// How CreateModel chose the orders: each input's dead time, then every ARX tried.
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
    t.AddRow({absl::StrCat(x.output_order()), absl::StrCat(x.input_order()),
              pct(x.horizon_pct()), pct(x.free_run_pct())});
  }
  t.Print(std::cout);
}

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

// The hold-out table of a rebuild: the new version, the ARX baseline and the version it was
// to replace, per output, in engineering units and % of span; then the gate's verdict.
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
  t.AddRow({"new version", "worst, % of span", Num(w.one_step()), Num(w.horizon()), Num(w.free_run())});
  t.AddRow({"ARX", "worst, % of span", Num(a.one_step()), Num(a.horizon()), Num(a.free_run())});
  t.Print(std::cout);
  std::cout << (v.gate_passed() ? "gate: passed" : absl::StrCat("gate: refused (", v.gate_reason(), ")"))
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

template <typename Response>
absl::Status Finish(const grpc::Status& status, const Response& response, bool json,
                    const std::function<void(const Response&)>& human) {
  if (!status.ok()) return FromGrpcStatus(status);
  if (json) {
    PrintJson(response);
  } else {
    human(response);
  }
  return absl::OkStatus();
}

}  // namespace
}  // namespace fmpc

int main(int argc, char** argv) {
  using namespace fmpc;  // NOLINT: the CLI's main only
  Globals g;
  CLI::App app{"fmpc: admin CLI of fmpc-server"};
  app.set_version_flag("--version", std::string("fmpc ") + FMPC_VERSION);
  app.require_subcommand(1);
  // Global options anywhere on the line (`fmpc model show cstr --json`): a subcommand passes the
  // options it does not know up to its parent; subcommands inherit this.
  app.fallthrough();
  // --help shows each option's default (subcommands inherit the option defaults).
  app.option_defaults()->always_capture_default();
  app.add_option("--server", g.client.server, "host:port ($FMPC_SERVER, default 127.0.0.1:50051)");
  app.add_option("--token", g.client.token, "bearer token ($FMPC_TOKEN)");
  app.add_option("--ca-cert", g.client.ca_cert_path, "PEM CA of the server ($FMPC_CA_CERT); turns TLS on");
  app.add_flag("--tls", g.client.tls, "TLS with the system roots");
  app.add_flag("--insecure", g.client.allow_insecure, "allow a token over plaintext beyond loopback");
  app.add_flag("--json", g.json, "machine-readable output (proto3 JSON)");
  app.add_option("--timeout", g.timeout_s, "seconds per call")->check(CLI::Range(1, 86400));
  Cli cli(g);
  absl::Status result;
  auto run = [&](auto&& body) {
    return [&, body] {
      result = cli.Connect();
      if (result.ok()) result = body();
    };
  };

  // health
  app.add_subcommand("health", "grpc.health.v1 check of the whole server")->callback(run([&] {
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    auto context = cli.c().NewContext();
    grpc::Status s = cli.c().health().Check(context.get(), request, &response);
    if (!s.ok()) return FromGrpcStatus(s);
    if (cli.json()) {
      PrintJson(response);
    } else {
      std::cout << grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status())
                << "\n";
    }
    return response.status() == grpc::health::v1::HealthCheckResponse::SERVING
               ? absl::OkStatus()
               : absl::UnavailableError("server is not serving");
  }));

  // model ...
  CLI::App* model = app.add_subcommand("model", "models: create, list, show, delete, reset");
  model->require_subcommand(1);
  CLI::App* create = model->add_subcommand("create", "create a model from --spec FILE or flags");
  std::string spec_path, name, mode = "joint", predictor;
  std::vector<std::string> outputs, inputs;
  double ts = 0.0;
  int n = 0, m = 0;
  std::string orders;
  create->add_option("--spec", spec_path, "TOML (.toml) or JSON model spec (fmpc.v1.ModelSpec)");
  create->add_option("--name", name, "model name (overrides the file's)");
  create->add_option("--output", outputs, "output tag TAG:LO:HI[:UNIT] (repeatable)");
  create->add_option("--input", inputs, "input tag TAG:LO:HI[:UNIT] (repeatable)");
  create->add_option("--ts", ts, "sample period, seconds");
  CLI::Option* n_flag = create->add_option("--n", n, "output order, with --m");
  CLI::Option* m_flag = create->add_option("--m", m, "input order, with --n");
  create
      ->add_option("--orders", orders,
                   "auto: the server chooses n, m from the tags' history (each input's dead time, "
                   "then the best ARX); the default when neither --n, --m nor --spec gives them")
      ->check(CLI::IsMember({"auto"}))
      ->excludes(n_flag)
      ->excludes(m_flag);
  n_flag->needs(m_flag);
  m_flag->needs(n_flag);
  create->add_option("--mode", mode, "similarity mode: joint or outputs")
      ->check(CLI::IsMember({"joint", "outputs"}));
  create->add_option("--predictor", predictor,
                     "auto (default: the best of local_model_network, local_linear and arx on "
                     "each rebuild's hold-out), local_linear, average, context, scheduled_linear, "
                     "hybrid, raw, arx, local_model_network");
  create->callback(run([&]() -> absl::Status {
    fmpc::v1::CreateModelRequest request;
    fmpc::v1::ModelSpec& spec = *request.mutable_spec();
    if (!spec_path.empty()) {
      absl::StatusOr<fmpc::v1::ModelSpec> loaded = LoadModelSpecFile(spec_path);
      if (!loaded.ok()) return loaded.status();
      spec = *loaded;
    } else {
      spec.set_output_order(n);
      spec.set_input_order(m);
      spec.mutable_fractal()->set_mode(mode == "outputs" ? fmpc::v1::SIMILARITY_MODE_OUTPUTS
                                                         : fmpc::v1::SIMILARITY_MODE_JOINT);
    }
    if (!orders.empty()) {
      spec.set_output_order(0);
      spec.set_input_order(0);
    }
    if (!name.empty()) spec.set_name(name);
    for (const auto& o : outputs) {
      absl::StatusOr<fmpc::v1::TagSpec> t = ParseTagFlag(o, "--output");
      if (!t.ok()) return t.status();
      *spec.add_outputs() = *t;
    }
    for (const auto& i : inputs) {
      absl::StatusOr<fmpc::v1::TagSpec> t = ParseTagFlag(i, "--input");
      if (!t.ok()) return t.status();
      *spec.add_inputs() = *t;
    }
    if (ts > 0.0) spec.set_sample_period_s(ts);
    if (!predictor.empty()) {
      fmpc::v1::PredictorVariant v;
      std::string upper = "PREDICTOR_VARIANT_";
      for (char ch : predictor) upper.push_back(static_cast<char>(std::toupper(ch)));
      if (!fmpc::v1::PredictorVariant_Parse(upper, &v)) {
        return absl::InvalidArgumentError(absl::StrCat("--predictor: unknown '", predictor, "'"));
      }
      spec.set_predictor(v);
    }
    fmpc::v1::Model response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::Model>(cli.c().models().CreateModel(context.get(), request, &response),
                                   response, cli.json(), [](const fmpc::v1::Model& r) {
                                     PrintModels({&r});
                                     if (r.has_orders_choice()) PrintOrdersChoice(r.orders_choice());
                                   });
  }));
  model->add_subcommand("list", "every model")->callback(run([&] {
    fmpc::v1::ListModelsResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::ListModelsResponse>(
        cli.c().models().ListModels(context.get(), {}, &response), response, cli.json(),
        [](const fmpc::v1::ListModelsResponse& r) {
          std::vector<const fmpc::v1::Model*> list;
          for (const auto& x : r.models()) list.push_back(&x);
          PrintModels(list);
        });
  }));
  std::string model_name;
  CLI::App* show = model->add_subcommand("show", "one model (its full spec with --json)");
  show->add_option("NAME", model_name)->required();
  show->callback(run([&] {
    fmpc::v1::GetModelRequest request;
    request.set_name(model_name);
    fmpc::v1::Model response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::Model>(cli.c().models().GetModel(context.get(), request, &response),
                                   response, cli.json(), [](const fmpc::v1::Model& r) {
                                     PrintModels({&r});
                                     if (r.has_orders_choice()) PrintOrdersChoice(r.orders_choice());
                                   });
  }));
  CLI::App* del = model->add_subcommand("delete", "delete a model and its rule sets");
  del->add_option("NAME", model_name)->required();
  del->callback(run([&] {
    fmpc::v1::DeleteModelRequest request;
    request.set_name(model_name);
    fmpc::v1::DeleteModelResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::DeleteModelResponse>(
        cli.c().models().DeleteModel(context.get(), request, &response), response, cli.json(),
        [&](const fmpc::v1::DeleteModelResponse& r) {
          std::cout << "deleted " << model_name << " (" << r.rule_sets_deleted()
                    << " rule sets)\n";
        });
  }));

  CLI::App* reset = model->add_subcommand(
      "reset", "forget the server's controller state of a model (plan, observer estimates)");
  reset->add_option("NAME", model_name)->required();
  reset->callback(run([&] {
    fmpc::v1::ResetControllerRequest request;
    request.set_model(model_name);
    fmpc::v1::ResetControllerResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::ResetControllerResponse>(
        cli.c().control().ResetController(context.get(), request, &response), response,
        cli.json(), [&](const fmpc::v1::ResetControllerResponse& r) {
          std::cout << model_name
                    << (r.had_state()
                            ? ": controller state forgotten; the next move starts fresh\n"
                            : ": no controller state was held\n");
        });
  }));

  // rules ...
  CLI::App* rules = app.add_subcommand("rules", "rule sets: rebuild, list, activate, rollback, stats");
  rules->require_subcommand(1);
  CLI::App* rebuild = rules->add_subcommand("rebuild", "build a new rule-set version");
  std::string from_text, to_text, rebuild_mode;
  bool no_activate = false;
  rebuild->add_option("MODEL", model_name)->required();
  rebuild->add_option("--from", from_text, "range start (µs or RFC 3339), inclusive");
  rebuild->add_option("--to", to_text, "range end (µs or RFC 3339), exclusive");
  rebuild->add_option("--mode", rebuild_mode, "joint or outputs (default: the model's)")
      ->check(CLI::IsMember({"joint", "outputs"}));
  rebuild->add_flag("--no-activate", no_activate, "store the version without activating it");
  bool force = false;
  rebuild->add_flag("--force", force,
                    "activate the new version even if it validates worse than the ARX baseline "
                    "or the active version");
  rebuild->callback(run([&]() -> absl::Status {
    fmpc::v1::RebuildRuleSetRequest request;
    request.set_model(model_name);
    if (!from_text.empty()) {
      absl::StatusOr<int64_t> t = ParseTimestampUs(from_text, "--from");
      if (!t.ok()) return t.status();
      request.set_from_us(*t);
    }
    if (!to_text.empty()) {
      absl::StatusOr<int64_t> t = ParseTimestampUs(to_text, "--to");
      if (!t.ok()) return t.status();
      request.set_to_us(*t);
    }
    if (!rebuild_mode.empty()) {
      request.set_mode_override(rebuild_mode == "outputs" ? fmpc::v1::SIMILARITY_MODE_OUTPUTS
                                                          : fmpc::v1::SIMILARITY_MODE_JOINT);
    }
    request.set_skip_activation(no_activate);
    request.set_force_activation(force);
    auto context = cli.c().NewContext(std::chrono::hours(6));
    auto reader = cli.c().models().RebuildRuleSet(context.get(), request);
    ProgressBar bar(!cli.json());
    fmpc::v1::RebuildEvent event;
    fmpc::v1::BuildStatistics done;
    bool have_done = false;
    // The phases in the order they run map onto one bar.
    auto position = [](fmpc::v1::RebuildPhase phase) {
      switch (phase) {
        case fmpc::v1::REBUILD_PHASE_VALIDATING:
          return 4.0;
        case fmpc::v1::REBUILD_PHASE_STORING:
          return 5.0;
        default:
          return static_cast<double>(phase) - 1.0;
      }
    };
    while (reader->Read(&event)) {
      if (event.has_progress()) {
        const auto& p = event.progress();
        bar.Update((position(p.phase()) + p.fraction()) / 6.0,
                   absl::StrCat(fmpc::v1::RebuildPhase_Name(p.phase()).substr(14), " ",
                                p.message()));
      } else if (event.has_done()) {
        done = event.done();
        have_done = true;
      }
    }
    bar.Done();
    grpc::Status s = reader->Finish();
    if (!s.ok()) return FromGrpcStatus(s);
    if (!have_done) return absl::InternalError("rebuild: stream ended without statistics");
    if (cli.json()) {
      PrintJson(done);
    } else {
      PrintStats(done);
    }
    return absl::OkStatus();
  }));
  CLI::App* list_sets = rules->add_subcommand("list", "rule-set versions of a model");
  list_sets->add_option("MODEL", model_name)->required();
  list_sets->callback(run([&] {
    fmpc::v1::ListRuleSetsRequest request;
    request.set_model(model_name);
    fmpc::v1::ListRuleSetsResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::ListRuleSetsResponse>(
        cli.c().models().ListRuleSets(context.get(), request, &response), response, cli.json(),
        [](const fmpc::v1::ListRuleSetsResponse& r) {
          Table t({"VERSION", "ACTIVE", "CREATED", "FROM", "TO", "|R1|", "|S|", "MODE",
                   "FREE RUN %", "ARX %", "GATE"});
          for (const auto& x : r.rule_sets()) {
            const fmpc::v1::ValidationReport& v = x.statistics().validation();
            t.AddRow({absl::StrCat(x.version()), x.active() ? "*" : "", Time(x.created_us()),
                      Time(x.from_us()), Time(x.to_us()),
                      absl::StrCat(x.statistics().raw_rule_count()),
                      absl::StrCat(x.statistics().fractal_rule_count()),
                      fmpc::v1::SimilarityMode_Name(x.statistics().mode()),
                      v.validated() ? Num(v.model().worst_percent_of_span().free_run()) : "-",
                      v.validated() ? Num(v.arx().worst_percent_of_span().free_run()) : "-",
                      !v.validated() ? "-" : v.gate_passed() ? "passed" : "refused"});
          }
          t.Print(std::cout);
        });
  }));
  int64_t version = 0;
  CLI::App* activate = rules->add_subcommand("activate", "make a version the active one");
  activate->add_option("MODEL", model_name)->required();
  activate->add_option("VERSION", version)->required();
  CLI::App* rollback = rules->add_subcommand("rollback", "undo the latest activation");
  rollback->add_option("MODEL", model_name)->required();
  auto print_activation = [&](const fmpc::v1::ActivationResponse& r) {
    std::cout << model_name << ": active version " << r.active_version() << " (was "
              << r.previous_version() << ")\n";
    if (r.has_validation()) PrintValidation(r.validation());
  };
  activate->callback(run([&] {
    fmpc::v1::ActivateRuleSetRequest request;
    request.set_model(model_name);
    request.set_version(version);
    fmpc::v1::ActivationResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::ActivationResponse>(
        cli.c().models().ActivateRuleSet(context.get(), request, &response), response,
        cli.json(), print_activation);
  }));
  rollback->callback(run([&] {
    fmpc::v1::RollbackRuleSetRequest request;
    request.set_model(model_name);
    fmpc::v1::ActivationResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::ActivationResponse>(
        cli.c().models().RollbackRuleSet(context.get(), request, &response), response,
        cli.json(), print_activation);
  }));
  CLI::App* stats = rules->add_subcommand("stats", "build statistics of a version (default: active)");
  stats->add_option("MODEL", model_name)->required();
  stats->add_option("VERSION", version, "version (default: the active one)");
  stats->callback(run([&]() -> absl::Status {
    fmpc::v1::ListRuleSetsRequest request;
    request.set_model(model_name);
    fmpc::v1::ListRuleSetsResponse response;
    auto context = cli.c().NewContext();
    grpc::Status s = cli.c().models().ListRuleSets(context.get(), request, &response);
    if (!s.ok()) return FromGrpcStatus(s);
    const int64_t wanted = version > 0 ? version : response.active_version();
    for (const auto& x : response.rule_sets()) {
      if (x.version() != wanted) continue;
      if (cli.json()) {
        PrintJson(x.statistics());
      } else {
        PrintStats(x.statistics());
      }
      return absl::OkStatus();
    }
    return absl::NotFoundError(wanted == 0 ? absl::StrCat("model '", model_name, "': no active rule set")
                                           : absl::StrCat("version: no version ", wanted));
  }));

  // ingest
  CLI::App* ingest = app.add_subcommand("ingest", "import historian samples from CSV");
  std::string csv_path;
  CsvImportOptions import_options;
  ingest->add_option("--csv", csv_path,
                     "long (tag,timestamp,value[,quality]) or wide (timestamp,TAG,...) CSV file")
      ->required();
  std::string time_unit = "auto";
  std::string time_zone;
  std::string quality_codes = "auto";
  ingest->add_option("--time-unit", time_unit,
                     "unit of numeric timestamps: auto (by magnitude), s, ms, us, ns");
  ingest->add_option("--tz", time_zone,
                     "time zone of date-times without an offset: UTC, +01:00, Europe/Berlin");
  ingest->add_option("--quality-codes", quality_codes,
                     "numeric qualities: auto (0/1/2, OPC DA 3-255, OPC UA >= 2^30), opc-da, "
                     "opc-ua");
  ingest->add_option("--batch", import_options.batch_samples, "samples per batch")
      ->check(CLI::Range(1, 100000));
  ingest->add_flag("--keep-first", import_options.keep_first, "keep stored samples on duplicates");
  ingest->callback(run([&]() -> absl::Status {
    FMPC_ASSIGN_OR_RETURN(import_options.read.time_unit,
                          ParseCsvTimeUnit(time_unit, "--time-unit"));
    if (!time_zone.empty()) {
      FMPC_ASSIGN_OR_RETURN(import_options.read.time_zone, ParseCsvTimeZone(time_zone, "--tz"));
    }
    FMPC_ASSIGN_OR_RETURN(import_options.read.quality_codes,
                          ParseCsvQualityCodes(quality_codes, "--quality-codes"));
    ProgressBar bar(!cli.json());
    import_options.progress = [&bar](double f, int64_t sent) {
      bar.Update(f, absl::StrCat(sent, " samples sent"));
    };
    absl::StatusOr<fmpc::v1::IngestResponse> r = ImportCsv(cli.c(), csv_path, import_options);
    bar.Done();
    if (!r.ok()) return r.status();
    if (cli.json()) {
      PrintJson(*r);
      return absl::OkStatus();
    }
    Table t({"SAMPLES", "ACCEPTED", "REPLACED", "KEPT_FIRST", "REJECTED"});
    t.AddRow({absl::StrCat(r->samples()), absl::StrCat(r->accepted()),
              absl::StrCat(r->replaced()), absl::StrCat(r->kept_first_skipped()),
              absl::StrCat(r->rejected())});
    t.Print(std::cout);
    for (const auto& e : r->errors()) {
      std::cout << "batch " << e.batch_index() << " sample " << e.sample_index() << ": "
                << e.message() << "\n";
    }
    return absl::OkStatus();
  }));

  // query / tags
  CLI::App* query = app.add_subcommand("query", "stored samples of tags");
  std::vector<std::string> tags;
  int limit = 0, last = 0;
  query->add_option("TAG", tags)->required();
  query->add_option("--from", from_text, "range start: µs, RFC 3339, now, or an age (-15m, -1h, -2d)");
  query->add_option("--to", to_text, "range end (as --from)");
  CLI::Option* limit_flag = query->add_option("--limit", limit, "the oldest N points per tag");
  query->add_option("--last", last, "the newest N points per tag (printed oldest first)")
      ->check(CLI::Range(1, 1000000))
      ->excludes(limit_flag);
  query->callback(run([&]() -> absl::Status {
    fmpc::v1::QueryRequest request;
    for (const auto& t : tags) request.add_tags(t);
    const int64_t now = absl::ToUnixMicros(absl::Now());
    if (!from_text.empty()) {
      absl::StatusOr<int64_t> t = ParseTimeArgUs(from_text, "--from", now);
      if (!t.ok()) return t.status();
      request.set_from_us(*t);
    }
    if (!to_text.empty()) {
      absl::StatusOr<int64_t> t = ParseTimeArgUs(to_text, "--to", now);
      if (!t.ok()) return t.status();
      request.set_to_us(*t);
    }
    request.set_limit(last > 0 ? last : limit);
    if (last > 0) request.set_order(fmpc::v1::QUERY_ORDER_DESCENDING);
    fmpc::v1::QueryResponse response;
    auto context = cli.c().NewContext();
    const grpc::Status status = cli.c().historian().Query(context.get(), request, &response);
    if (last > 0) {  // newest first from the server; people read oldest first
      for (auto& s : *response.mutable_series()) {
        std::reverse(s.mutable_points()->begin(), s.mutable_points()->end());
      }
    }
    return Finish<fmpc::v1::QueryResponse>(status, response, cli.json(),
        [](const fmpc::v1::QueryResponse& r) {
          if (r.series_size() > 1) {
            PrintAligned(r);
            return;
          }
          Table t({"TAG", "TIME", "VALUE", "QUALITY"});
          for (const auto& s : r.series()) {
            for (const auto& p : s.points()) {
              t.AddRow({s.tag(), FormatTimestampUs(p.timestamp_us()), Num(p.value()),
                        fmpc::v1::Quality_Name(p.quality()).substr(8)});
            }
          }
          t.Print(std::cout);
        });
  }));
  CLI::App* tags_cmd = app.add_subcommand("tags", "tags known to the historian");
  std::string prefix;
  tags_cmd->add_option("PREFIX", prefix);
  tags_cmd->callback(run([&] {
    fmpc::v1::ListTagsRequest request;
    request.set_prefix(prefix);
    fmpc::v1::ListTagsResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::ListTagsResponse>(
        cli.c().historian().ListTags(context.get(), request, &response), response, cli.json(),
        [](const fmpc::v1::ListTagsResponse& r) {
          Table t({"TAG", "UNIT", "FIRST", "LAST"});
          for (const auto& x : r.tags()) {
            t.AddRow({x.name(), x.unit(), Time(x.first_timestamp_us()),
                      Time(x.last_timestamp_us())});
          }
          t.Print(std::cout);
        });
  }));

  // predict / move
  CLI::App* predict = app.add_subcommand("predict", "predict a model's outputs (window from the historian)");
  int horizon = 10;
  std::vector<std::string> planned, setpoints;
  predict->add_option("MODEL", model_name)->required();
  predict->add_option("--horizon", horizon, "steps");
  std::string window_file, plan_file;
  predict->add_option("--input", planned, "planned input TAG=V[,V...] (last value held)");
  predict->add_option("--plan-file", plan_file,
                      "CSV: a header of input tags, one row per step (last value held)");
  predict->add_option("--window-file", window_file,
                      "CSV window: [timestamp,]TAG... header, one row per period, oldest first "
                      "(default: from the historian)");
  predict->add_option("--version", version, "rule-set version (default: active)");
  predict->callback(run([&]() -> absl::Status {
    fmpc::v1::PredictRequest request;
    request.set_model(model_name);
    request.set_horizon(horizon);
    request.set_rule_set_version(version);
    for (const auto& p : planned) {
      auto parsed = ParseTagValues(p, "--input");
      if (!parsed.ok()) return parsed.status();
      auto* tv = request.add_planned_inputs();
      tv->set_tag(parsed->first);
      for (double v : parsed->second) tv->add_values(v);
    }
    if (!plan_file.empty()) {
      FMPC_ASSIGN_OR_RETURN(CsvColumns plan, ReadColumnsFile(plan_file, "--plan-file"));
      AddTagValues(plan, request.mutable_planned_inputs());
    }
    if (planned.empty() && plan_file.empty()) {
      return absl::InvalidArgumentError("--input or --plan-file: give the planned inputs");
    }
    if (!window_file.empty()) {
      FMPC_ASSIGN_OR_RETURN(*request.mutable_window(), WindowFromFile(window_file));
    }
    fmpc::v1::PredictResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::PredictResponse>(
        cli.c().control().Predict(context.get(), request, &response), response, cli.json(),
        [](const fmpc::v1::PredictResponse& r) {
          std::vector<std::string> header = {"STEP"};
          for (const auto& o : r.predicted_outputs()) header.push_back(o.tag());
          header.push_back("COVERAGE");
          Table t(header);
          for (int j = 0; j < r.coverage_size(); ++j) {
            std::vector<std::string> row = {absl::StrCat(j + 1)};
            for (const auto& o : r.predicted_outputs()) row.push_back(Num(o.values(j)));
            row.push_back(Num(r.coverage(j)));
            t.AddRow(row);
          }
          t.Print(std::cout);
          std::cout << "rule set " << r.rule_set_version() << ", window end "
                    << Time(r.window_end_timestamp_us()) << ", extrapolated steps "
                    << r.extrapolated_steps() << ", steps outside the trusted range "
                    << r.out_of_range_steps() << "\n";
          if (r.extrapolated()) {
            std::cout << "warning: the model does not know this operating region (steps "
                         "without data or outside the tags' ranges); do not act on it\n";
          }
        });
  }));
  CLI::App* move = app.add_subcommand("move", "NMPC move u_k for set points (window from the historian)");
  move->add_option("MODEL", model_name)->required();
  move->add_option("--setpoint", setpoints, "TAG=VALUE per output")->required();
  int move_horizon = 0;
  move->add_option("--horizon", move_horizon, "prediction horizon N0 (0: the model's)")
      ->check(CLI::Range(0, 10000));
  move->add_option("--window-file", window_file, "CSV window as for predict (default: historian)");
  move->callback(run([&]() -> absl::Status {
    fmpc::v1::OptimizeMoveRequest request;
    request.set_model(model_name);
    for (const auto& p : setpoints) {
      auto parsed = ParseTagValues(p, "--setpoint");
      if (!parsed.ok()) return parsed.status();
      auto* sp = request.add_set_points();
      sp->set_tag(parsed->first);
      sp->set_value(parsed->second.front());
    }
    if (move_horizon > 0) request.mutable_overrides()->set_prediction_horizon(move_horizon);
    if (!window_file.empty()) {
      FMPC_ASSIGN_OR_RETURN(*request.mutable_window(), WindowFromFile(window_file));
    }
    fmpc::v1::OptimizeMoveResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::OptimizeMoveResponse>(
        cli.c().control().OptimizeMove(context.get(), request, &response), response, cli.json(),
        [](const fmpc::v1::OptimizeMoveResponse& r) {
          Table t({"INPUT", "MOVE"});
          for (const auto& mv : r.move()) t.AddRow({mv.tag(), Num(mv.value())});
          t.Print(std::cout);
          std::cout << fmpc::v1::FallbackRung_Name(r.summary().rung()) << ", "
                    << fmpc::v1::SolverStatus_Name(r.summary().status()) << ", "
                    << r.summary().iterations() << " iterations, "
                    << r.summary().solve_time_us() << " us: " << r.summary().message() << "\n";
          std::vector<std::string> d;
          for (const auto& x : r.estimated_disturbance()) {
            d.push_back(absl::StrCat(x.tag(), " ", Num(x.value())));
          }
          if (!d.empty()) std::cout << "estimated disturbance: " << absl::StrJoin(d, ", ") << "\n";
        });
  }));

  CLI::App* moves = app.add_subcommand("moves", "the recorded moves of a model (audit trail)");
  int moves_last = 20;
  moves->add_option("MODEL", model_name)->required();
  moves->add_option("--last", moves_last, "the newest N moves (printed oldest first)")
      ->check(CLI::Range(1, 10000));
  moves->callback(run([&] {
    fmpc::v1::ListMovesRequest request;
    request.set_model(model_name);
    request.set_limit(moves_last);
    fmpc::v1::ListMovesResponse response;
    auto context = cli.c().NewContext();
    return Finish<fmpc::v1::ListMovesResponse>(
        cli.c().control().ListMoves(context.get(), request, &response), response, cli.json(),
        [](const fmpc::v1::ListMovesResponse& r) { PrintMoves(r); });
  }));

  CLI::App* loop = app.add_subcommand(
      "loop", "DCS bridge: LoopSample JSON lines on stdin, one LoopAnswer line per sample out");
  std::vector<std::string> loop_setpoints;
  int loop_horizon = 0;
  loop->add_option("MODEL", model_name)->required();
  loop->add_option("--setpoint", loop_setpoints, "TAG=VALUE in force until a line sets its own");
  loop->add_option("--horizon", loop_horizon, "prediction horizon N0 (0: the model's)")
      ->check(CLI::Range(0, 10000));
  loop->callback(run([&]() -> absl::Status {
    BridgeOptions options;
    options.model = model_name;
    options.horizon = loop_horizon;
    for (const auto& p : loop_setpoints) {
      FMPC_ASSIGN_OR_RETURN(auto parsed, ParseTagValues(p, "--setpoint"));
      options.set_points[parsed.first] = parsed.second.front();
    }
    FMPC_ASSIGN_OR_RETURN(const BridgeSummary summary,
                          RunDcsBridge(cli.c(), options, std::cin, std::cout));
    std::fprintf(stderr, "fmpc loop: %lld lines, %lld moves\n",
                 static_cast<long long>(summary.lines), static_cast<long long>(summary.moves));
    return absl::OkStatus();
  }));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help and --version exit 0; a bad command line 2
  }
  return result.ok() ? 0 : Fail(result);
}
