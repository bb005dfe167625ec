// Model specs for the tests and benchmarks: one line instead of filling ModelSpec field by field.
#ifndef FMPC_TESTING_MODEL_SPECS_H_
#define FMPC_TESTING_MODEL_SPECS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/rules/model_spec.h"
#include "core/timeseries/scaling.h"

namespace fmpc::testing {

// One tag of a model and its engineering range.
struct Channel {
  std::string tag;
  EngineeringRange range;
};

// A spec of these outputs and inputs, sampled every `ts_us`, orders n and m (0 = chosen later).
inline ModelSpec SpecOf(const std::vector<Channel>& outputs, const std::vector<Channel>& inputs,
                        int64_t ts_us, int n, int m) {
  ModelSpec s;
  for (const Channel& c : outputs) {
    s.output_tags.push_back(c.tag);
    s.output_ranges.push_back(c.range);
  }
  for (const Channel& c : inputs) {
    s.input_tags.push_back(c.tag);
    s.input_ranges.push_back(c.range);
  }
  s.ts_us = ts_us;
  s.output_order = n;
  s.input_order = m;
  return s;
}

// `ny` outputs y0, y1, … over `output_range` and `nu` inputs u0, u1, … over `input_range`,
// Ts 1 s, orders n and m.
inline ModelSpec NumberedSpec(int ny, int nu, int n, int m,
                              EngineeringRange output_range = {0.0, 1.0},
                              EngineeringRange input_range = {0.0, 1.0}) {
  std::vector<Channel> outputs, inputs;
  for (int i = 0; i < ny; ++i) outputs.push_back({"y" + std::to_string(i), output_range});
  for (int i = 0; i < nu; ++i) inputs.push_back({"u" + std::to_string(i), input_range});
  return SpecOf(outputs, inputs, 1'000'000, n, m);
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_MODEL_SPECS_H_
