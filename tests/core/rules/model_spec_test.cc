#include "core/rules/model_spec.h"

#include <limits>

#include "gtest/gtest.h"
#include "testing/model_specs.h"

namespace fmpc {
namespace {

ModelSpec Siso() {
  return testing::SpecOf({{"T", {0.0, 1.0}}}, {{"Ti", {400.0, 440.0}}}, 15'000'000, 3, 3);
}

void ExpectInvalid(const ModelSpec& s, absl::string_view field) {
  const absl::Status st = s.Validate();
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << st;
  EXPECT_NE(st.message().find(field), absl::string_view::npos) << st;
}

TEST(ModelSpec, SisoThirdOrderHasEightAntecedentElements) {
  const ModelSpec s = Siso();
  EXPECT_TRUE(s.Validate().ok());
  EXPECT_EQ(s.antecedent_dim(), 8);
  EXPECT_EQ(s.OutputIndex(0, 0), 0);
  EXPECT_EQ(s.OutputIndex(3, 0), 3);
  EXPECT_EQ(s.InputIndex(0, 0), 4);
  EXPECT_EQ(s.InputIndex(3, 0), 7);
}

TEST(ModelSpec, MimoIndexingIsChannelFastest) {
  ModelSpec s = Siso();
  s.output_tags = {"y0", "y1"};
  s.output_ranges = {{0, 1}, {0, 1}};
  s.input_tags = {"u0", "u1", "u2"};
  s.input_ranges = {{0, 1}, {0, 1}, {0, 1}};
  s.output_order = 1;
  s.input_order = 0;
  ASSERT_TRUE(s.Validate().ok());
  EXPECT_EQ(s.antecedent_dim(), 2 * 2 + 3 * 1);
  EXPECT_EQ(s.OutputIndex(1, 1), 3);
  EXPECT_EQ(s.InputIndex(0, 2), 6);
  EXPECT_EQ(s.AllTags(), (std::vector<std::string>{"y0", "y1", "u0", "u1", "u2"}));
  EXPECT_EQ(s.AllRanges().size(), 5u);
}

TEST(ModelSpec, ValidationNamesTheField) {
  ModelSpec s = Siso();
  s.output_tags.clear();
  s.output_ranges.clear();
  ExpectInvalid(s, "output_tags");
  s = Siso();
  s.input_tags.clear();
  s.input_ranges.clear();
  ExpectInvalid(s, "input_tags");
  s = Siso();
  s.input_ranges.clear();
  ExpectInvalid(s, "input_ranges");
  s = Siso();
  s.input_ranges[0] = {5.0, 5.0};
  ExpectInvalid(s, "input_ranges[0]");
  s = Siso();
  s.output_ranges[0].hi = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid(s, "output_ranges[0]");
  s = Siso();
  s.input_tags[0] = "T";
  ExpectInvalid(s, "duplicate");
  s = Siso();
  s.input_tags[0] = "";
  ExpectInvalid(s, "input_tags[0]");
  s = Siso();
  s.disturbance_tags = {"Ai"};
  ExpectInvalid(s, "disturbance_ranges");
  s = Siso();
  s.ts_us = 0;
  ExpectInvalid(s, "ts_us");
  s = Siso();
  s.output_order = -1;
  ExpectInvalid(s, "output_order");
  s = Siso();
  s.input_order = ModelSpec::kMaxOrder + 1;
  ExpectInvalid(s, "input_order");
}

TEST(ModelSpec, RuleOptionsValidationNamesTheField) {
  ModelSpec s = Siso();
  s.rules.quantization_step = 0.0;
  ExpectInvalid(s, "rules.quantization_step");
  s = Siso();
  s.rules.quantization_step = std::numeric_limits<double>::infinity();
  ExpectInvalid(s, "rules.quantization_step");
  s = Siso();
  s.rules.alpha = -0.1;
  ExpectInvalid(s, "rules.alpha");
  s = Siso();
  s.rules.alpha = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid(s, "rules.alpha");
  s = Siso();
  s.rules.beta = -1.0;
  ExpectInvalid(s, "rules.beta");
  s = Siso();
  s.rules.beta = 0.0;  // with alpha = 0: nothing could ever fire
  ExpectInvalid(s, "rules.beta");
  s = Siso();
  s.rules.t_norm = static_cast<TNorm>(7);
  ExpectInvalid(s, "rules.t_norm");
  s = Siso();
  s.rules.softmin_sharpness = 0.0;
  ExpectInvalid(s, "rules.softmin_sharpness");
  s = Siso();
  s.rules.quantization_step = 0.02;
  s.rules.alpha = 0.01;
  s.rules.t_norm = TNorm::kSoftMin;
  EXPECT_TRUE(s.Validate().ok());
}

}  // namespace
}  // namespace fmpc
