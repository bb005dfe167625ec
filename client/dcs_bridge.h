// `fmpc loop MODEL`: a DCS bridge for any plant over a pipe. The DCS (or a script standing for it)
// writes one fmpc.v1.LoopSample per sample period to the bridge's input and reads one
// fmpc.v1.LoopAnswer back (proto/fmpc/v1/loop.proto; proto3 JSON, one object per line). Per line
// the bridge does the protocol a hand-written client would:
//   1. stamps the line at the nearest instant t_k of the model's Ts grid; stores its outputs and
//      disturbances at t_k and its inputs (the values applied since the last sample) at t_{k−1},
//      in one finished Historian.Ingest call (read-your-writes);
//   2. asks Control.OptimizeMove with no window (the server reads it from the historian) and the
//      set points in force (the line's, else the last line's, else --setpoint);
//   3. checks that the server's window ended at t_k and answers the move; the server records it
//      in the audit trail (`fmpc moves MODEL`).
// Anything that yields no move — a malformed line, a missing tag, a window not yet filled (the
// first max(n, m) lines), the server unreachable — is answered with hold = true and the error,
// and the bridge reads on: the plant keeps its inputs, the loop is not torn down by one bad sample.
//
// Thread-safety: none; one bridge per loop. The Connection needs the historian and operator roles
// (an admin token has both).
#ifndef FMPC_CLIENT_DCS_BRIDGE_H_
#define FMPC_CLIENT_DCS_BRIDGE_H_

#include <cstdint>
#include <istream>
#include <map>
#include <ostream>
#include <string>

#include "absl/status/status.h"
#include "client/connection.h"
#include "fmpc/v1/loop.pb.h"

namespace fmpc {

struct BridgeOptions {
  std::string model;
  std::map<std::string, double> set_points;  // in force until a line gives its own
  int horizon = 0;                           // prediction horizon override (0: the model's)
};

struct BridgeSummary {
  int64_t lines = 0;
  int64_t moves = 0;  // answers with hold = false
};

// Reads `in` to its end, one answer per line on `out` (flushed after each). Errors only for what
// stops every line: the model cannot be read (NOT_FOUND, UNAVAILABLE …) or `out` fails.
absl::StatusOr<BridgeSummary> RunDcsBridge(const Connection& connection,
                                           const BridgeOptions& options, std::istream& in,
                                           std::ostream& out);

// One LoopAnswer as its line (proto3 JSON, no newline), and one line parsed as a LoopSample
// (INVALID_ARGUMENT with the parser's message). Shared with the plant end of the pipe.
std::string LoopAnswerLine(const fmpc::v1::LoopAnswer& answer);
std::string LoopSampleLine(const fmpc::v1::LoopSample& sample);
absl::StatusOr<fmpc::v1::LoopSample> ParseLoopSample(const std::string& line);
absl::StatusOr<fmpc::v1::LoopAnswer> ParseLoopAnswer(const std::string& line);

}  // namespace fmpc

#endif  // FMPC_CLIENT_DCS_BRIDGE_H_
