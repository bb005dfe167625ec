// The model pipeline end to end inside core: historian-like samples → BuildModel → MakePredictor,
// and WindowAt against the samples it reads.
#include "core/model/model_pipeline.h"

#include <cmath>
#include <random>
#include <vector>

#include "gtest/gtest.h"
#include "testing/staircase_plant.h"

namespace fmpc {
namespace {

constexpr int64_t kTs = 2'000'000;  // 2 s

// Samples of y (tag 0) and u (tag 1) of the staircase plant on the grid for `rows` periods from
// `start_row`. u stamped at t_k is the input applied during [t_k, t_{k+1}).
std::vector<TagSamples> PlantRun(int rows, unsigned seed, int64_t start_row = 0) {
  std::mt19937 rng(seed);
  const testing::StaircaseRun run = testing::RunStaircasePlant(rows, &rng);
  std::vector<TagSamples> tags(2);
  for (int k = 0; k < rows; ++k) {
    const int64_t t = (start_row + k) * kTs;
    for (int tag = 0; tag < 2; ++tag) {
      tags[tag].timestamp_us.push_back(t);
      tags[tag].value.push_back(tag == 0 ? run.y[k] : run.u[k]);
      tags[tag].quality.push_back(Quality::kGood);
    }
  }
  return tags;
}

ModelDefinition Definition(PredictorKind predictor = PredictorKind::kLocalLinear) {
  ModelDefinition d;
  d.spec.output_tags = {"TI-1"};
  d.spec.input_tags = {"HIC-1.OP"};
  d.spec.output_ranges = {{390.0, 450.0}};
  d.spec.input_ranges = {{0.0, 100.0}};
  d.spec.ts_us = kTs;
  d.spec.output_order = 2;
  d.spec.input_order = 2;
  d.max_hold_us = 3 * kTs;
  d.predictor = predictor;
  if (predictor == PredictorKind::kContext) d.chi.context_width = 0.1;
  return d;
}

TEST(ModelPipeline, BuildsEveryPredictorAndPredictsFreshData) {
  const std::vector<TagSamples> train = PlantRun(3000, 1);
  const std::vector<TagSamples> fresh = PlantRun(400, 2);
  for (PredictorKind kind :
       {PredictorKind::kAverage, PredictorKind::kLocalLinear, PredictorKind::kContext,
        PredictorKind::kHybrid, PredictorKind::kRaw}) {
    SCOPED_TRACE(PredictorKindName(kind));
    const ModelDefinition d = Definition(kind);
    std::vector<int> phases;
    absl::StatusOr<BuiltModel> built =
        BuildModel(d, train, [&](BuildPhase phase, double, const std::string&) {
          phases.push_back(static_cast<int>(phase));
          return true;
        });
    ASSERT_TRUE(built.ok()) << built.status();
    EXPECT_TRUE(std::is_sorted(phases.begin(), phases.end()));
    EXPECT_EQ(built->statistics.samples_used, 6000);
    EXPECT_EQ(built->statistics.segments, 1);  // gap-free stretches, before the hold-out
    EXPECT_TRUE(built->validation.validated);
    EXPECT_GT(built->statistics.raw_rule_count, 100);
    EXPECT_GT(built->statistics.incremental_rule_count, 100);
    EXPECT_GT(built->statistics.fractal_rule_count, 0);
    absl::StatusOr<std::shared_ptr<const Predictor>> p = MakePredictor(d, built->encodings);
    ASSERT_TRUE(p.ok()) << p.status();
    // One-step predictions on a run the model was not built from: within 2 % of the span, and
    // far better than persistence (ŷ_{k+1} = y_k).
    double sse = 0.0, sse_persistence = 0.0;
    int count = 0;
    Eigen::MatrixXd prediction;
    for (int k = 2; k + 1 < 400; ++k) {
      History h;
      h.y.resize(1, 3);
      h.u.resize(1, 2);
      for (int j = 0; j < 3; ++j) h.y(0, j) = fresh[0].value[static_cast<size_t>(k - 2 + j)];
      for (int j = 0; j < 2; ++j) h.u(0, j) = fresh[1].value[static_cast<size_t>(k - 2 + j)];
      const Eigen::MatrixXd plan =
          Eigen::MatrixXd::Constant(1, 1, fresh[1].value[static_cast<size_t>(k)]);
      ASSERT_TRUE((*p)->Predict(h, plan, &prediction, nullptr, nullptr).ok());
      const double next = fresh[0].value[static_cast<size_t>(k + 1)];
      sse += std::pow(prediction(0, 0) - next, 2);
      sse_persistence += std::pow(h.y(0, 2) - next, 2);
      ++count;
    }
    EXPECT_LT(std::sqrt(sse / count), 0.02 * 60.0);
    EXPECT_LT(sse, 0.2 * sse_persistence);
  }
}

TEST(ModelPipeline, BuildHoldsOutTheNewestRowsAndScoresTheArxToo) {
  ModelDefinition d = Definition();
  d.validation.holdout_fraction = 0.25;
  absl::StatusOr<BuiltModel> built = BuildModel(d, PlantRun(2000, 5), {});
  ASSERT_TRUE(built.ok()) << built.status();
  const ValidationReport& v = built->validation;
  ASSERT_TRUE(v.validated) << v.note;
  EXPECT_EQ(v.holdout_rows, 500);
  EXPECT_EQ(v.fit_rows, 1500);
  EXPECT_EQ(v.holdout_from_us, 1500 * kTs);
  EXPECT_EQ(built->statistics.segments, 1);
  // Rules are fitted on the fit part only: 1500 rows give at most 1500 − 3 raw windows.
  EXPECT_LE(built->statistics.raw_rule_count, 1497);
  ASSERT_EQ(v.model.outputs.size(), 1u);
  ASSERT_EQ(v.arx.outputs.size(), 1u);
  for (const PredictorScore* s : {&v.model, &v.arx}) {
    EXPECT_GT(s->outputs[0].one_step, 0.0);
    EXPECT_LE(s->outputs[0].one_step, s->outputs[0].free_run);
    EXPECT_TRUE(std::isfinite(s->outputs[0].free_run));
  }
  EXPECT_LT(v.model.outputs[0].one_step, 0.02 * 60.0);
  // And it can serve the model itself.
  d.predictor = PredictorKind::kArx;
  absl::StatusOr<std::shared_ptr<const Predictor>> arx = MakePredictor(d, built->encodings);
  ASSERT_TRUE(arx.ok()) << arx.status();
  EXPECT_EQ((*arx)->output_order(), 2);
  ModelEncodings old = built->encodings;
  old.arx_blob.clear();
  EXPECT_TRUE(absl::IsFailedPrecondition(MakePredictor(d, old).status()));
}

TEST(ModelPipeline, NoHoldoutMeansNoValidation) {
  ModelDefinition d = Definition();
  d.validation.holdout_fraction = 0.0;
  absl::StatusOr<BuiltModel> built = BuildModel(d, PlantRun(500, 6), {});
  ASSERT_TRUE(built.ok()) << built.status();
  EXPECT_FALSE(built->validation.validated);
  EXPECT_EQ(built->validation.note, "not validated: holdout_fraction is 0");
  EXPECT_EQ(built->validation.fit_rows, 500);
}

TEST(ModelPipeline, CancelledBuildReturnsCancelled) {
  absl::StatusOr<BuiltModel> built = BuildModel(
      Definition(), PlantRun(500, 3),
      [](BuildPhase phase, double, const std::string&) { return phase != BuildPhase::kFractal; });
  EXPECT_TRUE(absl::IsCancelled(built.status())) << built.status();
}

TEST(ModelPipeline, TooLittleHistoryIsFailedPrecondition) {
  absl::StatusOr<BuiltModel> built = BuildModel(Definition(), PlantRun(3, 3), {});
  EXPECT_TRUE(absl::IsFailedPrecondition(built.status())) << built.status();
  EXPECT_NE(built.status().message().find("history:"), std::string::npos);
}

TEST(ModelPipeline, InvalidDefinitionNamesTheField) {
  ModelDefinition d = Definition();
  d.max_hold_us = 0;
  EXPECT_NE(BuildModel(d, PlantRun(100, 3), {}).status().message().find("max_hold_us"),
            std::string::npos);
  d = Definition(PredictorKind::kLocalLinear);
  d.chi.context_width = 0.2;  // a context on a predictor that does not use one
  EXPECT_NE(d.Validate().message().find("chi.context_width"), std::string::npos);
  d = Definition(PredictorKind::kContext);
  d.chi.context_width = 0.0;
  EXPECT_NE(d.Validate().message().find("chi.context_width"), std::string::npos);
}

TEST(ModelPipeline, WindowAtTakesTheNewestRows) {
  const ModelDefinition d = Definition();
  std::vector<TagSamples> tags = PlantRun(50, 4, 100);
  int64_t end_us = 0;
  absl::StatusOr<History> h = WindowAt(d, tags, &end_us);
  ASSERT_TRUE(h.ok()) << h.status();
  EXPECT_EQ(end_us, tags[0].timestamp_us.back());
  ASSERT_EQ(h->y.cols(), 3);
  ASSERT_EQ(h->u.cols(), 2);
  for (int j = 0; j < 3; ++j) EXPECT_EQ(h->y(0, j), tags[0].value[static_cast<size_t>(47 + j)]);
  // u_{k−2}, u_{k−1}: the inputs applied during the two periods before sample k.
  for (int j = 0; j < 2; ++j) EXPECT_EQ(h->u(0, j), tags[1].value[static_cast<size_t>(47 + j)]);
  EXPECT_GE(WindowReadSpanUs(d), 3 * kTs + d.max_hold_us);
}

TEST(ModelPipeline, WindowAtNamesATagWithoutSamples) {
  std::vector<TagSamples> tags = PlantRun(50, 4);
  tags[1] = TagSamples{};
  absl::StatusOr<History> h = WindowAt(Definition(), tags, nullptr);
  EXPECT_TRUE(absl::IsFailedPrecondition(h.status())) << h.status();
  EXPECT_NE(h.status().message().find("HIC-1.OP"), std::string::npos);
}

}  // namespace
}  // namespace fmpc
