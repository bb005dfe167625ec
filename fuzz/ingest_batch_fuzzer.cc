// Ingest request validation: bytes → fmpc.v1.IngestBatch → FromProto
// (server/historian_conversion.h) → PrepareBatches, the validation every SampleStore runs before
// writing (storage/sample_store.h). Must never crash; every sample is either kept (and then valid)
// or counted as rejected.
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "fmpc/v1/historian.pb.h"
#include "fuzz/fuzz_check.h"
#include "server/historian_conversion.h"
#include "storage/sample_store.h"

using ::fmpc::fuzz::Check;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fmpc::v1::IngestBatch batch;
  if (!batch.ParseFromArray(data, static_cast<int>(size))) return 0;
  const int64_t given = batch.samples_size();
  std::vector<fmpc::SampleBatch> batches;
  batches.push_back(fmpc::FromProto(&batch));
  Check(batch.samples_size() == 0);  // moved out, as the header promises
  Check(static_cast<int64_t>(batches[0].samples.size()) == given);

  const fmpc::IngestResult result = fmpc::PrepareBatches(batches);
  Check(result.samples == given);
  Check(result.rejected + static_cast<int64_t>(batches[0].samples.size()) == given);
  Check(result.errors.size() <= fmpc::kMaxReportedIngestErrors);
  for (size_t i = 0; i < batches[0].samples.size(); ++i) {
    const fmpc::HistorianSample& s = batches[0].samples[i];
    Check(fmpc::ValidateSample(s).ok());
    if (i > 0) {
      const fmpc::HistorianSample& p = batches[0].samples[i - 1];
      Check(p.tag < s.tag || (p.tag == s.tag && p.timestamp_us <= s.timestamp_us));
    }
  }
  fmpc::v1::IngestResponse response;
  fmpc::ToProto(result, &response);
  return 0;
}
