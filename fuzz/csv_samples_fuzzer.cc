// CSV import (client/csv_samples.h): arbitrary bytes as a file for CsvSampleReader, read in small
// batches to the end or the first error. Must never crash or loop; an error names the source and
// line; every sample read satisfies the format's promises.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

#include "client/csv_samples.h"
#include "fuzz/fuzz_check.h"

using ::fmpc::fuzz::Check;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::istringstream in(text);
  fmpc::CsvSampleReader reader(&in, "fuzz.csv");
  std::vector<fmpc::CsvSample> batch;
  // Every successful non-empty batch consumes at least one line, so this loop ends; the bound
  // is there to turn a regression into a crash instead of a hang.
  for (size_t rounds = 0; rounds <= size + 1; ++rounds) {
    const absl::Status status = reader.ReadBatch(3, &batch);
    if (!status.ok()) {
      Check(status.message().find("fuzz.csv:") == 0);
      break;
    }
    if (batch.empty()) break;
    Check(batch.size() <= 3);
    for (const fmpc::CsvSample& s : batch) {
      Check(!s.tag.empty());
      Check(std::isfinite(s.value) || s.quality == fmpc::CsvQuality::kBad);
    }
    Check(rounds < size + 1);
  }
  Check(reader.bytes_read() <= static_cast<int64_t>(size) + 1);

  // The single-line parser directly, on the first line.
  const std::string first = text.substr(0, text.find('\n'));
  (void)fmpc::ParseCsvSampleLine(first, "fuzz.csv:1");
  return 0;
}
