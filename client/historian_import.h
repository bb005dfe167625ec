// Streams a CSV file (client/csv_samples.h) into Historian.Ingest in batches, reporting progress
// as the fraction of the file's bytes read. The whole file is one Ingest stream: the answer's
// counts cover every line; a malformed line aborts before the stream is closed (the batches
// already sent are committed — REPLACE makes a re-run idempotent).
#ifndef FMPC_CLIENT_HISTORIAN_IMPORT_H_
#define FMPC_CLIENT_HISTORIAN_IMPORT_H_

#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "client/connection.h"
#include "client/csv_samples.h"
#include "fmpc/v1/historian.pb.h"

namespace fmpc {

struct CsvImportOptions {
  int batch_samples = 10000;  // samples per IngestBatch, [1, 100000]
  bool keep_first = false;    // DUPLICATE_POLICY_KEEP_FIRST instead of REPLACE
  CsvReadOptions read;        // time unit, time zone, quality codes (client/csv_samples.h)
  std::function<void(double fraction, int64_t samples)> progress;  // may be empty
};

// INVALID_ARGUMENT "FILE:LINE: field: ..." for a malformed line; the server's status otherwise.
absl::StatusOr<fmpc::v1::IngestResponse> ImportCsv(const Connection& connection,
                                                   const std::string& path,
                                                   const CsvImportOptions& options);

// `samples` in one Ingest call of batches of `batch_samples`, finished before returning (read-
// your-writes: the next call sees them). Errors: the call's status prefixed "Historian.Ingest: ",
// or INTERNAL naming the first sample the server rejected. No samples: no call.
absl::Status IngestSamples(const Connection& connection,
                           const std::vector<fmpc::v1::Sample>& samples, int batch_samples = 20000);

}  // namespace fmpc

#endif  // FMPC_CLIENT_HISTORIAN_IMPORT_H_
