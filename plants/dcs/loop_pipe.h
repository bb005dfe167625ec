// The plant end of `fmpc loop` (client/dcs_bridge.h): a simulated plant as the DCS of a pipe. Every
// sample k of a closed-loop scenario is written as one fmpc.v1.LoopSample line — every output
// y_k as measured and every input u_{k−1} as applied, stamped t_k, with the scenario's set points
// r_k of the controlled outputs — and the move u_k is read back from one LoopAnswer line. A hold
// answer keeps u_{k−1}. Before sample 0 the plant writes `preroll` lines of its initial steady
// state (t_{−preroll} … t_{−1}) and keeps that state whatever they are answered, so that the
// bridge's window is full at sample 0, as the in-process runner pads its history.
//
// Time: t_k = start_us + k·Ts, start_us a multiple of Ts (the plant's scenario period).
//
// Thread-safety: none; one pipe per run. The streams are not owned.
#ifndef FMPC_PLANTS_DCS_LOOP_PIPE_H_
#define FMPC_PLANTS_DCS_LOOP_PIPE_H_

#include <cstdint>
#include <istream>
#include <ostream>
#include <string>

#include "absl/status/statusor.h"
#include "plants/closed_loop.h"

namespace fmpc {

struct LoopPipeOptions {
  std::string scenario;  // a closed-loop scenario (scenario.h)
  int64_t start_us = 0;  // t_0; 0 = the wall clock floored to Ts, plus preroll + 10 periods
  int preroll = 10;      // steady-state lines before sample 0, >= 0
};

struct LoopPipeResult {
  ClosedLoopResult result;
  int64_t start_us = 0;
  int lines = 0;  // LoopSample lines written, pre-roll included
  int moves = 0;  // answers of samples k >= 0 that moved
  int holds = 0;  // answers of samples k >= 0 that held
};

// Errors: the scenario's or the plant's; INVALID_ARGUMENT for a bad start_us; DATA_LOSS when the
// answers end early (the bridge exited) or an answer does not parse, naming the sample; and an
// answer whose move lacks a manipulated input.
absl::StatusOr<LoopPipeResult> RunLoopPipe(const LoopPipeOptions& options, std::istream& answers,
                                           std::ostream& samples);

}  // namespace fmpc

#endif  // FMPC_PLANTS_DCS_LOOP_PIPE_H_
