#include "server/rule_set_builder.h"

namespace fmpc {

absl::StatusOr<fmpc::v1::BuildStatistics> BuildRuleSet(
    const ServiceContext& /*context*/, const fmpc::v1::RebuildRuleSetRequest& /*request*/,
    RebuildProgressSink& /*sink*/) {
  return absl::UnimplementedError(
      "RebuildRuleSet: the rule engine (core/rules, core/fractal) is not wired into this server "
      "build yet");
}

absl::StatusOr<std::shared_ptr<const Predictor>> MakePredictor(
    const fmpc::v1::ModelSpec& /*spec*/, const RuleSet& /*rule_set*/) {
  return absl::UnimplementedError(
      "rule set: decoding stored rule sets is not wired into this server build yet");
}

}  // namespace fmpc
