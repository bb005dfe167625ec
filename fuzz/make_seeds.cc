// Writes the seed corpora of the fuzzers into DIR/NAME/ (DIR is normally fuzz/corpus):
//   fmpc_fuzz_seeds DIR
// Blob seeds are stored without their CRC trailer, as the blob fuzzers take them (they append
// the right checksum so that mutations reach the decoder behind it). Request seeds start with
// the byte that picks the model spec (fuzz_model_specs.h). Small on purpose: a few hundred bytes
// to a few kilobytes each.
#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/fractal/fractal_reducer.h"
#include "core/fractal/fractal_rule_set.h"
#include "core/fractal/incremental_rules.h"
#include "core/rules/binary_io.h"
#include "core/rules/raw_rule_set.h"
#include "fmpc/v1/control.pb.h"
#include "fmpc/v1/historian.pb.h"
#include "fmpc/v1/models.pb.h"
#include "fuzz/fuzz_model_specs.h"
#include "testing/model_specs.h"

namespace {

namespace fs = std::filesystem;

void Write(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream out(dir / name, std::ios::binary);
  out << bytes;
  std::printf("%s/%s: %zu bytes\n", dir.string().c_str(), name.c_str(), bytes.size());
}

std::string StripCrc(const std::string& blob) {
  return blob.substr(0, blob.size() - fmpc::kBlobTrailerBytes);
}

fmpc::ModelSpec CoreSpec(int ny, int nu, int n, int m) {
  fmpc::ModelSpec s = fmpc::testing::NumberedSpec(ny, nu, n, m);
  s.rules.beta = 0.1;
  return s;
}

// A first-order response to a slow square wave, scaled: columns y then u.
Eigen::MatrixXd FirstOrder(int rows, double a) {
  Eigen::MatrixXd seg(rows, 2);
  double y = 0.5;
  for (int k = 0; k < rows; ++k) {
    const double u = (k / 7) % 2 == 0 ? 0.2 : 0.8;
    seg(k, 0) = y;
    seg(k, 1) = u;
    y = a * y + (1.0 - a) * u;
  }
  return seg;
}

void RawSeeds(const fs::path& dir) {
  auto tiny = fmpc::RawRuleSet::FromRules(CoreSpec(1, 1, 0, 0), {0.1, 0.2, 0.3, 0.4}, {0.3, 0.5});
  if (tiny.ok()) Write(dir, "from_rules", StripCrc(tiny->EncodeBlob()));
  fmpc::ModelSpec spec = CoreSpec(1, 1, 2, 1);
  spec.rules.quantization_step = 0.05;
  spec.rules.beta.reset();
  spec.rules.t_norm = fmpc::TNorm::kSoftMin;
  const std::vector<Eigen::MatrixXd> segs = {FirstOrder(60, 0.7)};
  auto built = fmpc::RawRuleSet::BuildFromScaled(spec, segs);
  if (built.ok()) Write(dir, "quantized", StripCrc(built->EncodeBlob()));
}

void FractalSeeds(const fs::path& dir) {
  for (int variant = 0; variant < 2; ++variant) {
    fmpc::IncrementalLayout layout;
    layout.n = 2;
    layout.m = 2;
    const Eigen::MatrixXd seg = FirstOrder(80, variant == 0 ? 0.6 : 0.9);
    std::vector<fmpc::ScaledSegment> segments(1);
    segments[0].y = seg.col(0);
    segments[0].u = seg.col(1);
    auto rules = fmpc::ExtractIncrementalRules(segments, layout);
    if (!rules.ok()) continue;
    fmpc::FractalOptions options;
    if (variant == 1) {
      options.mode = fmpc::SimilarityMode::kOutputs;
      options.context_band = 0.2;
    }
    auto set = fmpc::ReduceRules(*rules, options);
    if (set.ok()) {
      Write(dir, variant == 0 ? "joint" : "outputs_banded",
            StripCrc(fmpc::EncodeFractalRuleSet(*set)));
    }
  }
}

void AddValues(fmpc::v1::TagValues* tv, const std::string& tag, std::vector<double> values) {
  tv->set_tag(tag);
  for (double v : values) tv->add_values(v);
}

void RequestSeeds(const fs::path& root) {
  const fmpc::v1::ModelSpec& siso = fmpc::fuzz::SpecFor(0);
  const fmpc::v1::ModelSpec& mimo = fmpc::fuzz::SpecFor(1);
  {
    fmpc::v1::PredictRequest r;
    r.set_model(siso.name());
    r.set_horizon(5);
    AddValues(r.add_planned_inputs(), "FC-1", {1.0, 2.0});
    AddValues(r.mutable_window()->add_series(), "TI-1", {40.0, 41.0});
    AddValues(r.mutable_window()->add_series(), "FC-1", {1.0});
    r.mutable_window()->set_end_timestamp_us(1'700'000'000'000'000);
    Write(root / "predict_request", "siso", std::string(1, '\0') + r.SerializeAsString());
  }
  {
    fmpc::v1::PredictRequest r;
    r.set_model(mimo.name());
    r.set_horizon(3);
    AddValues(r.add_planned_inputs(), "FC-1", {1.0, 2.0, 3.0});
    AddValues(r.add_planned_inputs(), "FC-2", {0.0});
    fmpc::v1::Window* w = r.mutable_window();
    AddValues(w->add_series(), "TI-1", {350.0, 351.0, 352.0, 353.0});
    AddValues(w->add_series(), "AI-2", {0.1, 0.2, 0.3, 0.4});
    AddValues(w->add_series(), "FC-1", {1.0, 1.5});
    AddValues(w->add_series(), "FC-2", {0.0, 0.5});
    AddValues(w->add_series(), "TI-9", {300.0, 300.0, 300.0, 300.0});
    Write(root / "predict_request", "mimo", std::string(1, '\1') + r.SerializeAsString());
  }
  {
    fmpc::v1::OptimizeMoveRequest r;
    r.set_model(mimo.name());
    fmpc::v1::TagValue* sp = r.add_set_points();
    sp->set_tag("TI-1");
    sp->set_value(360.0);
    sp = r.add_set_points();
    sp->set_tag("AI-2");
    sp->set_value(0.5);
    fmpc::v1::NmpcOverrides* o = r.mutable_overrides();
    o->set_prediction_horizon(12);
    o->set_control_horizon(3);
    o->add_output_weights(1.0);
    o->add_output_weights(2.0);
    o->add_move_weights(0.1);
    o->add_move_weights(0.1);
    fmpc::v1::InputLimits* l = o->add_input_limits();
    l->set_tag("FC-2");
    l->set_u_min(-1.0);
    l->set_u_max(1.0);
    fmpc::v1::OutputLimits* ol = o->add_output_limits();
    ol->set_tag("AI-2");
    ol->set_y_min(0.0);
    ol->set_slack_weight(10.0);
    o->set_max_iterations(50);
    o->set_max_solve_time_ms(100.0);
    fmpc::v1::Window* w = r.mutable_window();
    AddValues(w->add_series(), "TI-1", {350.0, 351.0, 352.0, 353.0});
    AddValues(w->add_series(), "AI-2", {0.1, 0.2, 0.3, 0.4});
    AddValues(w->add_series(), "FC-1", {1.0, 1.5});
    AddValues(w->add_series(), "FC-2", {0.0, 0.5});
    Write(root / "optimize_move_request", "mimo", std::string(1, '\1') + r.SerializeAsString());
    fmpc::v1::OptimizeMoveRequest s;
    s.set_model(siso.name());
    sp = s.add_set_points();
    sp->set_tag("TI-1");
    sp->set_value(50.0);
    Write(root / "optimize_move_request", "siso_defaults",
          std::string(1, '\0') + s.SerializeAsString());
  }
  {
    fmpc::v1::IngestBatch b;
    const char* tags[] = {"TI-1", "FC-1", "TI-1"};
    for (int i = 0; i < 3; ++i) {
      fmpc::v1::Sample* s = b.add_samples();
      s->set_tag(tags[i]);
      s->set_timestamp_us(1'700'000'000'000'000 + (2 - i) * 1'000'000);
      s->set_value(40.0 + i);
    }
    fmpc::v1::Sample* bad = b.add_samples();
    bad->set_tag("AI-2");
    bad->set_timestamp_us(-1);
    bad->set_value(std::nan(""));
    Write(root / "ingest_batch", "mixed", b.SerializeAsString());
  }
  Write(root / "csv_samples", "plain",
        "tag,timestamp,value,quality\n"
        "TI-1,1700000000000000,41.5,GOOD\n"
        "# comment\n"
        "\n"
        "FC-1,1700000001000000,2.25\n"
        "\"A,\"\"B\",2023-11-14T22:13:20Z,1e3,uncertain\n"
        "AI-2,2023-11-14T22:13:21.5+01:00,nan,BAD\r\n"
        "LI-1,1700000002000000,-0.5,2\n");
  Write(root / "csv_samples", "bad_line", "TI-1,1700000000000000,41.5\nTI-1,soon,abc\n");
  Write(root / "csv_samples", "wide",
        "\xEF\xBB\xBF"
        "Date/Time,TI-1,FC-1,TI-1.quality\r\n"
        "2026-12-20 15:00:00+01:00,41.5,2,192\r\n"
        "1797775210,,2.5,0x80000000\r\n"
        "1797775220.5,nan,3,Bad_SensorFailure\r\n");
}

// The gRPC fuzzer's seeds: a method byte (grpc_request_fuzzer.cc's order) and one valid message
// for the models the fuzzer's server holds (fuzz_model_specs.h 0 and 1).
void GrpcSeeds(const fs::path& dir) {
  const fmpc::v1::ModelSpec& siso = fmpc::fuzz::SpecFor(0);
  const fmpc::v1::ModelSpec& mimo = fmpc::fuzz::SpecFor(1);
  auto seed = [&dir](const std::string& name, int method, const google::protobuf::Message& m) {
    Write(dir, name, std::string(1, static_cast<char>(method)) + m.SerializeAsString());
  };
  fmpc::v1::PredictRequest predict;
  predict.set_model(siso.name());
  predict.set_horizon(10);
  AddValues(predict.add_planned_inputs(), "FC-1", {4.0, 6.0});
  seed("predict_from_historian", 0, predict);
  fmpc::v1::OptimizeMoveRequest move;
  move.set_model(mimo.name());
  for (const auto& [tag, value] : {std::pair<const char*, double>{"TI-1", 360.0}, {"AI-2", 0.4}}) {
    fmpc::v1::TagValue* sp = move.add_set_points();
    sp->set_tag(tag);
    sp->set_value(value);
  }
  seed("optimize_move_from_historian", 1, move);
  fmpc::v1::QueryRequest query;
  query.add_tags("TI-1");
  query.set_limit(5);
  query.set_order(fmpc::v1::QUERY_ORDER_DESCENDING);
  seed("query", 2, query);
  seed("list_tags", 3, fmpc::v1::ListTagsRequest());
  fmpc::v1::CreateModelRequest create;
  *create.mutable_spec() = siso;
  create.mutable_spec()->set_name("fuzz-new");
  seed("create_model", 4, create);
  fmpc::v1::GetModelRequest get;
  get.set_name(mimo.name());
  seed("get_model", 5, get);
  fmpc::v1::ListRuleSetsRequest sets;
  sets.set_model(siso.name());
  seed("list_rule_sets", 7, sets);
  fmpc::v1::ActivateRuleSetRequest activate;
  activate.set_model(siso.name());
  activate.set_version(1);
  seed("activate", 8, activate);
  fmpc::v1::ListMovesRequest moves;
  moves.set_model(mimo.name());
  moves.set_limit(5);
  seed("list_moves", 10, moves);
  fmpc::v1::ResetControllerRequest reset;
  reset.set_model(siso.name());
  seed("reset_controller", 11, reset);
  fmpc::v1::IngestBatch batch;
  for (int i = 0; i < 3; ++i) {
    fmpc::v1::Sample* s = batch.add_samples();
    s->set_tag("TI-1");
    s->set_timestamp_us(3'000'000'000 + i * 1'000'000);
    s->set_value(50.0 + i);
  }
  Write(dir, "ingest", std::string(1, '\x0c') + std::string(1, '\0') + batch.SerializeAsString());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fmpc_fuzz_seeds DIR\n");
    return 2;
  }
  const fs::path root = argv[1];
  RawSeeds(root / "raw_rule_set_blob");
  FractalSeeds(root / "fractal_rule_set_blob");
  RequestSeeds(root);
  GrpcSeeds(root / "grpc_request");
  return 0;
}
