// The χ{S} tuning that predicts the CSTR best (docs/MODEL.md; the Fig. 7 closed-loop test):
// S in joint mode with ε 0.05 and η 1e-4; χ local linear on the context u_k filtered with
// e^{−Ts/τ} = 0.78 (15 s / 60 s, the residence-time pole), context width 0.1, K = 16 neighbours.
// One definition for the tests and benchmarks that build it.
#ifndef FMPC_TESTING_CSTR_FRACTAL_TUNING_H_
#define FMPC_TESTING_CSTR_FRACTAL_TUNING_H_

#include "core/fractal/fractal_options.h"

namespace fmpc::testing {

inline FractalOptions CstrReduceOptions() {
  FractalOptions o;
  o.mode = SimilarityMode::kJoint;
  o.epsilon = 0.05;
  o.eta = 1e-4;
  return o;
}

inline ChiOptions CstrChiOptions() {
  ChiOptions c;
  c.variant = ChiVariant::kLocalLinear;
  c.context_width = 0.1;
  c.context_filter = 0.78;
  c.neighbors = 16;
  return c;
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_CSTR_FRACTAL_TUNING_H_
