// The model fmpc-bench can prepare for itself (--prepare-model NAME), so that a load run needs
// nothing but an empty server: 2000 s of a first-order SISO plant y[k+1] = 0.9 y[k] + 0.8 u[k]
// (Ts = 1 s, a pseudo-random binary-ish input held 5 s) ingested on tags "<NAME>.y" and
// "<NAME>.u", the model NAME (n = m = 1, y in [0, 10], u in [0, 1]) created and its rule set
// rebuilt and activated. An existing model of that name with an active rule set is used as is.
//
// Errors: the failing call's status, its message prefixed with the step ("--prepare-model:
// CreateModel: ..."). Needs a token with the admin role when the server has tokens.
#ifndef FMPC_BENCH_SERVER_BENCH_FIXTURE_H_
#define FMPC_BENCH_SERVER_BENCH_FIXTURE_H_

#include <string>

#include "absl/status/status.h"
#include "client/connection.h"

namespace fmpc {

absl::Status PrepareBenchModel(const Connection& connection, const std::string& name);

}  // namespace fmpc

#endif  // FMPC_BENCH_SERVER_BENCH_FIXTURE_H_
