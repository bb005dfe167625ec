#include <cctype>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "client/cli/commands.h"
#include "client/cli/printers.h"
#include "client/model_spec_file.h"
#include "client/progress_bar.h"
#include "client/table.h"
#include "client/timestamp.h"
#include "core/base/status_macros.h"
#include "fmpc/v1/models.grpc.pb.h"

namespace fmpc::cli {

namespace v1 = fmpc::v1;

ModelCommands::ModelCommands(CLI::App* app, Cli* cli) : cli_(cli) {
  CLI::App* model = app->add_subcommand("model", "models: create, list, show, delete, reset");
  model->require_subcommand(1);
  AddCreate(model);
  AddReadAndDelete(model);
  CLI::App* rules =
      app->add_subcommand("rules", "rule sets: rebuild, list, activate, rollback, stats");
  rules->require_subcommand(1);
  AddRebuild(rules);
  AddVersions(rules);
}

void ModelCommands::AddCreate(CLI::App* model) {
  CLI::App* create = model->add_subcommand("create", "create a model from --spec FILE or flags");
  create->add_option("--spec", spec_path_, "TOML (.toml) or JSON model spec (fmpc.v1.ModelSpec)");
  create->add_option("--name", name_, "model name (overrides the file's)");
  create->add_option("--output", outputs_, "output tag TAG:LO:HI[:UNIT] (repeatable)");
  create->add_option("--input", inputs_, "input tag TAG:LO:HI[:UNIT] (repeatable)");
  create->add_option("--ts", ts_, "sample period, seconds");
  CLI::Option* n_flag = create->add_option("--n", n_, "output order, with --m");
  CLI::Option* m_flag = create->add_option("--m", m_, "input order, with --n");
  create
      ->add_option("--orders", orders_,
                   "auto: the server chooses n, m from the tags' history (each input's dead time, "
                   "then the best ARX); the default when neither --n, --m nor --spec gives them")
      ->check(CLI::IsMember({"auto"}))
      ->excludes(n_flag)
      ->excludes(m_flag);
  n_flag->needs(m_flag);
  m_flag->needs(n_flag);
  create->add_option("--mode", mode_, "similarity mode: joint or outputs")
      ->check(CLI::IsMember({"joint", "outputs"}));
  create->add_option("--predictor", predictor_,
                     "auto (default: the best of local_model_network, local_linear and arx on "
                     "each rebuild's hold-out), local_linear, average, context, scheduled_linear, "
                     "hybrid, raw, arx, local_model_network");
  create->callback(cli_->Run([this] { return Create(); }));
}

absl::Status ModelCommands::Create() const {
  v1::CreateModelRequest request;
  v1::ModelSpec& spec = *request.mutable_spec();
  if (!spec_path_.empty()) {
    FMPC_ASSIGN_OR_RETURN(spec, LoadModelSpecFile(spec_path_));
  } else {
    spec.set_output_order(n_);
    spec.set_input_order(m_);
    spec.mutable_fractal()->set_mode(mode_ == "outputs" ? v1::SIMILARITY_MODE_OUTPUTS
                                                        : v1::SIMILARITY_MODE_JOINT);
  }
  if (!orders_.empty()) {
    spec.set_output_order(0);
    spec.set_input_order(0);
  }
  if (!name_.empty()) spec.set_name(name_);
  for (const auto& o : outputs_) {
    FMPC_ASSIGN_OR_RETURN(*spec.add_outputs(), ParseTagFlag(o, "--output"));
  }
  for (const auto& i : inputs_) {
    FMPC_ASSIGN_OR_RETURN(*spec.add_inputs(), ParseTagFlag(i, "--input"));
  }
  if (ts_ > 0.0) spec.set_sample_period_s(ts_);
  if (!predictor_.empty()) {
    v1::PredictorVariant v;
    std::string upper = "PREDICTOR_VARIANT_";
    for (char ch : predictor_) upper.push_back(static_cast<char>(std::toupper(ch)));
    if (!v1::PredictorVariant_Parse(upper, &v)) {
      return absl::InvalidArgumentError(absl::StrCat("--predictor: unknown '", predictor_, "'"));
    }
    spec.set_predictor(v);
  }
  return cli_->Unary(cli_->c().models(), &v1::Models::Stub::CreateModel, request,
                     [](const v1::Model& r) {
                       PrintModels({&r});
                       if (r.has_orders_choice()) PrintOrdersChoice(r.orders_choice());
                     });
}

void ModelCommands::AddReadAndDelete(CLI::App* model) {
  model->add_subcommand("list", "every model")->callback(cli_->Run([this] {
    return cli_->Unary(cli_->c().models(), &v1::Models::Stub::ListModels, v1::ListModelsRequest(),
                       [](const v1::ListModelsResponse& r) {
                         std::vector<const v1::Model*> list;
                         for (const auto& x : r.models()) list.push_back(&x);
                         PrintModels(list);
                       });
  }));
  CLI::App* show = model->add_subcommand("show", "one model (its full spec with --json)");
  show->add_option("NAME", model_name_)->required();
  show->callback(cli_->Run([this] {
    v1::GetModelRequest request;
    request.set_name(model_name_);
    return cli_->Unary(cli_->c().models(), &v1::Models::Stub::GetModel, request,
                       [](const v1::Model& r) {
                         PrintModels({&r});
                         if (r.has_orders_choice()) PrintOrdersChoice(r.orders_choice());
                       });
  }));
  CLI::App* del = model->add_subcommand("delete", "delete a model and its rule sets");
  del->add_option("NAME", model_name_)->required();
  del->callback(cli_->Run([this] {
    v1::DeleteModelRequest request;
    request.set_name(model_name_);
    return cli_->Unary(cli_->c().models(), &v1::Models::Stub::DeleteModel, request,
                       [this](const v1::DeleteModelResponse& r) {
                         std::cout << "deleted " << model_name_ << " (" << r.rule_sets_deleted()
                                   << " rule sets)\n";
                       });
  }));
  CLI::App* reset = model->add_subcommand(
      "reset", "forget the server's controller state of a model (plan, observer estimates)");
  reset->add_option("NAME", model_name_)->required();
  reset->callback(cli_->Run([this] {
    v1::ResetControllerRequest request;
    request.set_model(model_name_);
    return cli_->Unary(cli_->c().control(), &v1::Control::Stub::ResetController, request,
                       [this](const v1::ResetControllerResponse& r) {
                         std::cout << model_name_
                                   << (r.had_state() ? ": controller state forgotten; the next "
                                                       "move starts fresh\n"
                                                     : ": no controller state was held\n");
                       });
  }));
}

void ModelCommands::AddRebuild(CLI::App* rules) {
  CLI::App* rebuild = rules->add_subcommand("rebuild", "build a new rule-set version");
  rebuild->add_option("MODEL", model_name_)->required();
  rebuild->add_option("--from", from_text_, "range start (µs or RFC 3339), inclusive");
  rebuild->add_option("--to", to_text_, "range end (µs or RFC 3339), exclusive");
  rebuild->add_option("--mode", rebuild_mode_, "joint or outputs (default: the model's)")
      ->check(CLI::IsMember({"joint", "outputs"}));
  rebuild->add_flag("--no-activate", no_activate_, "store the version without activating it");
  rebuild->add_flag("--force", force_,
                    "activate the new version even if it validates worse than the ARX baseline "
                    "or the active version");
  rebuild->callback(cli_->Run([this] { return Rebuild(); }));
}

absl::Status ModelCommands::Rebuild() const {
  v1::RebuildRuleSetRequest request;
  request.set_model(model_name_);
  if (!from_text_.empty()) {
    FMPC_ASSIGN_OR_RETURN(const int64_t t, ParseTimestampUs(from_text_, "--from"));
    request.set_from_us(t);
  }
  if (!to_text_.empty()) {
    FMPC_ASSIGN_OR_RETURN(const int64_t t, ParseTimestampUs(to_text_, "--to"));
    request.set_to_us(t);
  }
  if (!rebuild_mode_.empty()) {
    request.set_mode_override(rebuild_mode_ == "outputs" ? v1::SIMILARITY_MODE_OUTPUTS
                                                         : v1::SIMILARITY_MODE_JOINT);
  }
  request.set_skip_activation(no_activate_);
  request.set_force_activation(force_);
  auto context = cli_->c().NewContext(std::chrono::hours(6));
  auto reader = cli_->c().models().RebuildRuleSet(context.get(), request);
  ProgressBar bar(!cli_->json());
  // The phases in the order they run map onto one bar.
  auto position = [](v1::RebuildPhase phase) {
    switch (phase) {
      case v1::REBUILD_PHASE_VALIDATING:
        return 4.0;
      case v1::REBUILD_PHASE_STORING:
        return 5.0;
      default:
        return static_cast<double>(phase) - 1.0;
    }
  };
  v1::RebuildEvent event;
  v1::BuildStatistics done;
  bool have_done = false;
  while (reader->Read(&event)) {
    if (event.has_progress()) {
      const auto& p = event.progress();
      bar.Update((position(p.phase()) + p.fraction()) / 6.0,
                 absl::StrCat(v1::RebuildPhase_Name(p.phase()).substr(14), " ", p.message()));
    } else if (event.has_done()) {
      done = event.done();
      have_done = true;
    }
  }
  bar.Done();
  const grpc::Status s = reader->Finish();
  if (s.ok() && !have_done) return absl::InternalError("rebuild: stream ended without statistics");
  return cli_->Answer(s, done, [](const v1::BuildStatistics& d) { PrintStats(d); });
}

void ModelCommands::AddVersions(CLI::App* rules) {
  CLI::App* list = rules->add_subcommand("list", "rule-set versions of a model");
  list->add_option("MODEL", model_name_)->required();
  list->callback(cli_->Run([this] {
    v1::ListRuleSetsRequest request;
    request.set_model(model_name_);
    return cli_->Unary(
        cli_->c().models(), &v1::Models::Stub::ListRuleSets, request,
        [](const v1::ListRuleSetsResponse& r) {
          Table t({"VERSION", "ACTIVE", "CREATED", "FROM", "TO", "|R1|", "|S|", "MODE",
                   "FREE RUN %", "ARX %", "GATE"});
          for (const auto& x : r.rule_sets()) {
            const v1::ValidationReport& v = x.statistics().validation();
            t.AddRow({absl::StrCat(x.version()), x.active() ? "*" : "", Time(x.created_us()),
                      Time(x.from_us()), Time(x.to_us()),
                      absl::StrCat(x.statistics().raw_rule_count()),
                      absl::StrCat(x.statistics().fractal_rule_count()),
                      v1::SimilarityMode_Name(x.statistics().mode()),
                      v.validated() ? Num(v.model().worst_percent_of_span().free_run()) : "-",
                      v.validated() ? Num(v.arx().worst_percent_of_span().free_run()) : "-",
                      !v.validated()    ? "-"
                      : v.gate_passed() ? "passed"
                                        : "refused"});
          }
          t.Print(std::cout);
        });
  }));
  CLI::App* activate = rules->add_subcommand("activate", "make a version the active one");
  activate->add_option("MODEL", model_name_)->required();
  activate->add_option("VERSION", version_)->required();
  activate->callback(cli_->Run([this] {
    v1::ActivateRuleSetRequest request;
    request.set_model(model_name_);
    request.set_version(version_);
    return cli_->Unary(cli_->c().models(), &v1::Models::Stub::ActivateRuleSet, request,
                       [this](const v1::ActivationResponse& r) { PrintActivation(r); });
  }));
  CLI::App* rollback = rules->add_subcommand("rollback", "undo the latest activation");
  rollback->add_option("MODEL", model_name_)->required();
  rollback->callback(cli_->Run([this] {
    v1::RollbackRuleSetRequest request;
    request.set_model(model_name_);
    return cli_->Unary(cli_->c().models(), &v1::Models::Stub::RollbackRuleSet, request,
                       [this](const v1::ActivationResponse& r) { PrintActivation(r); });
  }));
  CLI::App* stats =
      rules->add_subcommand("stats", "build statistics of a version (default: active)");
  stats->add_option("MODEL", model_name_)->required();
  stats->add_option("VERSION", version_, "version (default: the active one)");
  stats->callback(cli_->Run([this] { return Stats(); }));
}

void ModelCommands::PrintActivation(const v1::ActivationResponse& r) const {
  std::cout << model_name_ << ": active version " << r.active_version() << " (was "
            << r.previous_version() << ")\n";
  if (r.has_validation()) PrintValidation(r.validation());
}

absl::Status ModelCommands::Stats() const {
  v1::ListRuleSetsRequest request;
  request.set_model(model_name_);
  v1::ListRuleSetsResponse response;
  auto context = cli_->c().NewContext();
  const grpc::Status s = cli_->c().models().ListRuleSets(context.get(), request, &response);
  if (!s.ok()) return FromGrpcStatus(s);
  const int64_t wanted = version_ > 0 ? version_ : response.active_version();
  for (const auto& x : response.rule_sets()) {
    if (x.version() == wanted) {
      return cli_->Answer(s, x.statistics(), [](const v1::BuildStatistics& d) { PrintStats(d); });
    }
  }
  return absl::NotFoundError(wanted == 0
                                 ? absl::StrCat("model '", model_name_, "': no active rule set")
                                 : absl::StrCat("version: no version ", wanted));
}

}  // namespace fmpc::cli
