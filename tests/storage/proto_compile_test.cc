// The generated fmpc.v1 headers build with the project's warnings on the including file, and the
// messages keep the wire defaults the service contract relies on.
#include <string>

#include "fmpc/v1/common.pb.h"
#include "fmpc/v1/control.grpc.pb.h"
#include "fmpc/v1/historian.grpc.pb.h"
#include "fmpc/v1/models.grpc.pb.h"
#include "google/protobuf/descriptor.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "gtest/gtest.h"

namespace fmpc {
namespace {

TEST(ProtoApi, UnsetQualityAndPolicyMeanGoodAndReplace) {
  fmpc::v1::Sample sample;
  EXPECT_EQ(sample.quality(), fmpc::v1::QUALITY_GOOD);
  fmpc::v1::IngestBatch batch;
  EXPECT_EQ(batch.duplicate_policy(), fmpc::v1::DUPLICATE_POLICY_REPLACE);
}

TEST(ProtoApi, IngestBatchRoundTripsThroughTheWire) {
  fmpc::v1::IngestBatch batch;
  batch.set_duplicate_policy(fmpc::v1::DUPLICATE_POLICY_KEEP_FIRST);
  fmpc::v1::Sample* s = batch.add_samples();
  s->set_tag("TI-101");
  s->set_timestamp_us(1'700'000'000'000'000);
  s->set_value(412.5);
  s->set_quality(fmpc::v1::QUALITY_BAD);
  std::string wire;
  ASSERT_TRUE(batch.SerializeToString(&wire));
  fmpc::v1::IngestBatch back;
  ASSERT_TRUE(back.ParseFromString(wire));
  ASSERT_EQ(back.samples_size(), 1);
  EXPECT_EQ(back.samples(0).tag(), "TI-101");
  EXPECT_EQ(back.samples(0).timestamp_us(), 1'700'000'000'000'000);
  EXPECT_EQ(back.samples(0).value(), 412.5);
  EXPECT_EQ(back.samples(0).quality(), fmpc::v1::QUALITY_BAD);
  EXPECT_EQ(back.duplicate_policy(), fmpc::v1::DUPLICATE_POLICY_KEEP_FIRST);
}

TEST(ProtoApi, OptionalWindowHasPresence) {
  fmpc::v1::PredictRequest request;
  EXPECT_FALSE(request.has_window());
  request.mutable_window()->add_series()->set_tag("y");
  EXPECT_TRUE(request.has_window());
}

TEST(ProtoApi, ServiceDescriptorsNameEveryRpc) {
  const auto* pool = google::protobuf::DescriptorPool::generated_pool();
  const auto* historian = pool->FindServiceByName("fmpc.v1.Historian");
  ASSERT_NE(historian, nullptr);
  EXPECT_NE(historian->FindMethodByName("Ingest"), nullptr);
  EXPECT_TRUE(historian->FindMethodByName("Ingest")->client_streaming());
  const auto* models = pool->FindServiceByName("fmpc.v1.Models");
  ASSERT_NE(models, nullptr);
  for (const char* name : {"CreateModel", "GetModel", "ListModels", "DeleteModel", "RebuildRuleSet",
                           "ListRuleSets", "ActivateRuleSet", "RollbackRuleSet"}) {
    EXPECT_NE(models->FindMethodByName(name), nullptr) << name;
  }
  EXPECT_TRUE(models->FindMethodByName("RebuildRuleSet")->server_streaming());
  const auto* control = pool->FindServiceByName("fmpc.v1.Control");
  ASSERT_NE(control, nullptr);
  EXPECT_NE(control->FindMethodByName("Predict"), nullptr);
  EXPECT_NE(control->FindMethodByName("OptimizeMove"), nullptr);
  // The health stubs are linked only when used (static library): use one, as a client would.
  grpc::health::v1::HealthCheckRequest check;
  EXPECT_EQ(check.service(), "");
  const auto* health = pool->FindServiceByName("grpc.health.v1.Health");
  ASSERT_NE(health, nullptr);
  EXPECT_NE(health->FindMethodByName("Check"), nullptr);
}

}  // namespace
}  // namespace fmpc
