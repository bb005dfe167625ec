#include "client/historian_import.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/csv_samples.h"

namespace fmpc {

absl::StatusOr<fmpc::v1::IngestResponse> ImportCsv(const Connection& connection,
                                                   const std::string& path,
                                                   const CsvImportOptions& options) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("--csv: cannot read '", path, "'"));
  std::error_code ec;
  const double file_bytes = static_cast<double>(std::filesystem::file_size(path, ec));
  CsvSampleReader reader(&in, path, options.read);
  // An import may take long: no deadline beyond an hour.
  auto context = connection.NewContext(std::chrono::hours(1));
  fmpc::v1::IngestResponse response;
  auto stream = connection.historian().Ingest(context.get(), &response);
  std::vector<CsvSample> samples;
  int64_t sent = 0;
  for (;;) {
    absl::Status read = reader.ReadBatch(options.batch_samples, &samples);
    if (!read.ok()) {
      context->TryCancel();
      stream->Finish();
      return read;
    }
    if (samples.empty()) break;
    fmpc::v1::IngestBatch batch;
    batch.set_duplicate_policy(options.keep_first ? fmpc::v1::DUPLICATE_POLICY_KEEP_FIRST
                                                  : fmpc::v1::DUPLICATE_POLICY_REPLACE);
    batch.mutable_samples()->Reserve(static_cast<int>(samples.size()));
    for (const CsvSample& s : samples) {
      fmpc::v1::Sample* p = batch.add_samples();
      p->set_tag(s.tag);
      p->set_timestamp_us(s.timestamp_us);
      p->set_value(s.value);
      p->set_quality(static_cast<fmpc::v1::Quality>(static_cast<int>(s.quality)));
    }
    if (!stream->Write(batch)) break;  // the server ended the call; Finish says why
    sent += static_cast<int64_t>(samples.size());
    if (options.progress) {
      options.progress(file_bytes > 0 ? static_cast<double>(reader.bytes_read()) / file_bytes : 1.0,
                       sent);
    }
  }
  stream->WritesDone();
  absl::Status status = FromGrpcStatus(stream->Finish());
  if (!status.ok()) return status;
  return response;
}

absl::Status IngestSamples(const Connection& connection,
                           const std::vector<fmpc::v1::Sample>& samples, int batch_samples) {
  if (samples.empty()) return absl::OkStatus();
  const size_t batch = static_cast<size_t>(std::max(batch_samples, 1));
  auto context = connection.NewContext();
  fmpc::v1::IngestResponse response;
  auto writer = connection.historian().Ingest(context.get(), &response);
  for (size_t begin = 0; begin < samples.size(); begin += batch) {
    fmpc::v1::IngestBatch b;
    const size_t end = std::min(samples.size(), begin + batch);
    for (size_t i = begin; i < end; ++i) *b.add_samples() = samples[i];
    if (!writer->Write(b)) break;  // the call failed; Finish() says why
  }
  writer->WritesDone();
  const absl::Status status = FromGrpcStatus(writer->Finish());
  if (!status.ok()) {
    return absl::Status(status.code(), absl::StrCat("Historian.Ingest: ", status.message()));
  }
  if (response.rejected() > 0) {
    std::string first;
    if (response.errors_size() > 0) {
      const fmpc::v1::IngestError& e = response.errors(0);
      first = absl::StrCat("; first: batch ", e.batch_index(), " sample ", e.sample_index(), " ",
                           e.field(), ": ", e.message());
    }
    return absl::InternalError(absl::StrCat("Historian.Ingest: the server rejected ",
                                            response.rejected(), " of ", samples.size(), " samples",
                                            first));
  }
  return absl::OkStatus();
}

}  // namespace fmpc
