#include "bench/server/bench_fixture.h"

#include <cstdint>
#include <memory>

#include "absl/strings/str_cat.h"

namespace fmpc {
namespace {

absl::Status Failed(const char* step, const grpc::Status& s) {
  return absl::Status(static_cast<absl::StatusCode>(s.error_code()),
                      absl::StrCat("--prepare-model: ", step, ": ", s.error_message()));
}

fmpc::v1::TagSpec Tag(const std::string& name, double lo, double hi) {
  fmpc::v1::TagSpec tag;
  tag.set_tag(name);
  tag.set_range_lo(lo);
  tag.set_range_hi(hi);
  return tag;
}

}  // namespace

absl::Status PrepareBenchModel(const Connection& connection, const std::string& name) {
  {
    fmpc::v1::GetModelRequest request;
    request.set_name(name);
    fmpc::v1::Model model;
    const grpc::Status s = CallUnary(connection, connection.models(),
                                     &fmpc::v1::Models::Stub::GetModel, request, &model);
    if (s.ok() && model.active_rule_set_version() > 0) return absl::OkStatus();
    if (!s.ok() && s.error_code() != grpc::StatusCode::NOT_FOUND) return Failed("GetModel", s);
    if (s.ok()) {
      // Exists without a rule set: fall through to the rebuild.
    } else {
      const std::string y = name + ".y";
      const std::string u_tag = name + ".u";
      fmpc::v1::IngestBatch batch;
      double y_value = 2.0;
      double u = 0.5;
      std::uint32_t state = 12345u;
      for (int k = 0; k < 2000; ++k) {
        if (k % 5 == 0) {
          state = state * 1103515245u + 12345u;
          u = 0.2 + 0.6 * static_cast<double>((state >> 16) & 0xffu) / 255.0;
        }
        for (int which = 0; which < 2; ++which) {
          fmpc::v1::Sample* sample = batch.add_samples();
          sample->set_tag(which == 0 ? y : u_tag);
          sample->set_timestamp_us(std::int64_t{k} * 1'000'000);
          sample->set_value(which == 0 ? y_value : u);
        }
        y_value = 0.9 * y_value + 0.8 * u;
      }
      fmpc::v1::IngestResponse ingested;
      auto ingest_context = connection.NewContext();
      auto writer = connection.historian().Ingest(ingest_context.get(), &ingested);
      writer->Write(batch);
      writer->WritesDone();
      const grpc::Status is = writer->Finish();
      if (!is.ok()) return Failed("Ingest", is);

      fmpc::v1::CreateModelRequest create;
      fmpc::v1::ModelSpec* spec = create.mutable_spec();
      spec->set_name(name);
      *spec->add_outputs() = Tag(y, 0.0, 10.0);
      *spec->add_inputs() = Tag(u_tag, 0.0, 1.0);
      spec->set_sample_period_s(1.0);
      spec->set_output_order(1);
      spec->set_input_order(1);
      fmpc::v1::Model created;
      auto create_context = connection.NewContext();
      const grpc::Status cs =
          connection.models().CreateModel(create_context.get(), create, &created);
      if (!cs.ok()) return Failed("CreateModel", cs);
    }
  }
  fmpc::v1::RebuildRuleSetRequest rebuild;
  rebuild.set_model(name);
  // The benchmarks time a model's calls whatever it validates to.
  rebuild.set_force_activation(true);
  auto context = connection.NewContext(std::chrono::milliseconds(600000));
  auto reader = connection.models().RebuildRuleSet(context.get(), rebuild);
  fmpc::v1::RebuildEvent event;
  while (reader->Read(&event)) {
  }
  const grpc::Status s = reader->Finish();
  return s.ok() ? absl::OkStatus() : Failed("RebuildRuleSet", s);
}

}  // namespace fmpc
