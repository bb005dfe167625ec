#include "fuzz/fuzz_model_specs.h"

#include <cstdlib>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "server/models_conversion.h"

namespace fmpc::fuzz {
namespace {

void AddTag(google::protobuf::RepeatedPtrField<fmpc::v1::TagSpec>* list, const std::string& tag,
            double lo, double hi) {
  fmpc::v1::TagSpec* t = list->Add();
  t->set_tag(tag);
  t->set_range_lo(lo);
  t->set_range_hi(hi);
}

fmpc::v1::ModelSpec Make(int index) {
  fmpc::v1::ModelSpec spec;
  spec.set_name("fuzz-" + std::to_string(index));
  spec.set_sample_period_s(1.0);
  switch (index) {
    case 0:  // SISO, the smallest orders.
      AddTag(spec.mutable_outputs(), "TI-1", 0.0, 100.0);
      AddTag(spec.mutable_inputs(), "FC-1", 0.0, 10.0);
      spec.set_output_order(1);
      spec.set_input_order(1);
      break;
    case 1:  // 2x2 with a disturbance and output/input limits in the defaults.
      AddTag(spec.mutable_outputs(), "TI-1", 300.0, 400.0);
      AddTag(spec.mutable_outputs(), "AI-2", 0.0, 1.0);
      AddTag(spec.mutable_inputs(), "FC-1", 0.0, 10.0);
      AddTag(spec.mutable_inputs(), "FC-2", -5.0, 5.0);
      AddTag(spec.mutable_disturbances(), "TI-9", 280.0, 320.0);
      spec.set_output_order(3);
      spec.set_input_order(2);
      {
        fmpc::v1::InputLimits* l = spec.mutable_nmpc()->add_input_limits();
        l->set_tag("FC-1");
        l->set_u_min(1.0);
        l->set_u_max(9.0);
        l->set_du_max(0.5);
        fmpc::v1::OutputLimits* o = spec.mutable_nmpc()->add_output_limits();
        o->set_tag("TI-1");
        o->set_y_max(390.0);
        o->set_slack_weight(100.0);
      }
      break;
    default:  // Long orders, one input, explicit horizons.
      AddTag(spec.mutable_outputs(), "LI-1", 0.0, 2.0);
      AddTag(spec.mutable_inputs(), "FV-1", 0.0, 1.0);
      spec.set_output_order(20);
      spec.set_input_order(20);
      spec.mutable_nmpc()->set_prediction_horizon(30);
      spec.mutable_nmpc()->set_control_horizon(5);
      break;
  }
  const absl::Status valid = ValidateModelSpec(spec);
  if (!valid.ok()) std::abort();  // a broken fixture, not a finding
  return WithServerDefaults(spec);
}

}  // namespace

const fmpc::v1::ModelSpec& SpecFor(int index) {
  static const std::vector<fmpc::v1::ModelSpec>* specs = [] {
    auto* v = new std::vector<fmpc::v1::ModelSpec>;
    for (int i = 0; i < kFuzzSpecCount; ++i) v->push_back(Make(i));
    return v;
  }();
  return (*specs)[static_cast<size_t>(index)];
}

}  // namespace fmpc::fuzz
