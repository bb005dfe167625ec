#include "server/historian_conversion.h"

#include <set>
#include <string>

#include "absl/strings/str_cat.h"
#include "server/quoted.h"

namespace fmpc {

absl::Status CheckBatch(const fmpc::v1::IngestBatch& batch, int32_t batch_index) {
  if (!fmpc::v1::DuplicatePolicy_IsValid(batch.duplicate_policy())) {
    return absl::InvalidArgumentError(absl::StrCat(
        "batches[", batch_index, "].duplicate_policy: unknown value ", batch.duplicate_policy()));
  }
  return absl::OkStatus();
}

SampleBatch FromProto(fmpc::v1::IngestBatch* batch) {
  SampleBatch out;
  out.duplicate_policy = batch->duplicate_policy() == fmpc::v1::DUPLICATE_POLICY_KEEP_FIRST
                             ? DuplicatePolicy::kKeepFirst
                             : DuplicatePolicy::kReplace;
  out.samples.resize(static_cast<std::size_t>(batch->samples_size()));
  for (int i = 0; i < batch->samples_size(); ++i) {
    fmpc::v1::Sample* in = batch->mutable_samples(i);
    HistorianSample& s = out.samples[static_cast<std::size_t>(i)];
    s.tag = std::move(*in->mutable_tag());
    s.timestamp_us = in->timestamp_us();
    s.value = in->value();
    // Unknown wire values are kept as they are, so ValidateSample reports "quality".
    s.quality = static_cast<Quality>(static_cast<int>(in->quality()));
  }
  batch->Clear();
  return out;
}

void ToProto(const IngestResult& result, fmpc::v1::IngestResponse* out) {
  out->set_batches(result.batches);
  out->set_samples(result.samples);
  out->set_accepted(result.accepted);
  out->set_replaced(result.replaced);
  out->set_kept_first_skipped(result.kept_first_skipped);
  out->set_rejected(result.rejected);
  for (const IngestError& e : result.errors) {
    fmpc::v1::IngestError* pe = out->add_errors();
    pe->set_batch_index(e.batch_index);
    pe->set_sample_index(e.sample_index);
    pe->set_field(e.field);
    pe->set_message(e.message);
  }
}

absl::StatusOr<SampleQuery> FromProto(const fmpc::v1::QueryRequest& request) {
  if (request.tags().empty()) {
    return absl::InvalidArgumentError("tags: at least one tag is required");
  }
  std::set<std::string> seen;
  SampleQuery query;
  for (int i = 0; i < request.tags_size(); ++i) {
    if (request.tags(i).size() > kMaxTagBytes) {
      // No such tag can exist (ingest refuses it): unknown, said without a trip to the store.
      return absl::NotFoundError(
          absl::StrCat("tags[", i, "]: unknown tag ", Quoted(request.tags(i))));
    }
    if (!seen.insert(request.tags(i)).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("tags[", i, "]: ", Quoted(request.tags(i)), " is listed twice"));
    }
    query.tags.push_back(request.tags(i));
  }
  if (request.to_us() != 0 && request.to_us() <= request.from_us()) {
    return absl::InvalidArgumentError(
        absl::StrCat("to_us: must be > from_us (or 0 = no bound), got ", request.to_us(),
                     " <= ", request.from_us()));
  }
  if (request.limit() < 0 || request.limit() > kMaxQueryLimit) {
    return absl::InvalidArgumentError(absl::StrCat("limit: must be in [0, ", kMaxQueryLimit,
                                                   "] (0 = default), got ", request.limit()));
  }
  if (!fmpc::v1::QueryOrder_IsValid(request.order())) {
    return absl::InvalidArgumentError(absl::StrCat("order: unknown value ", request.order()));
  }
  query.from_us = request.from_us();
  query.to_us = request.to_us();
  query.limit = request.limit();
  query.order = request.order() == fmpc::v1::QUERY_ORDER_DESCENDING ? SampleOrder::kDescending
                                                                    : SampleOrder::kAscending;
  query.exclude_bad = request.exclude_bad();
  return query;
}

void ToProto(const std::vector<TagSeries>& series, fmpc::v1::QueryResponse* out) {
  for (const TagSeries& s : series) {
    fmpc::v1::TagSeries* ps = out->add_series();
    ps->set_tag(s.tag);
    ps->set_truncated(s.truncated);
    ps->mutable_points()->Reserve(static_cast<int>(s.points.size()));
    for (const StoredPoint& p : s.points) {
      fmpc::v1::Point* pp = ps->add_points();
      pp->set_timestamp_us(p.timestamp_us);
      pp->set_value(p.value);
      pp->set_quality(static_cast<fmpc::v1::Quality>(static_cast<int>(p.quality)));
    }
  }
}

void ToProto(const std::vector<TagInfo>& tags, fmpc::v1::ListTagsResponse* out) {
  for (const TagInfo& t : tags) {
    fmpc::v1::TagInfo* pt = out->add_tags();
    pt->set_name(t.name);
    pt->set_created_us(t.created_us);
    pt->set_first_timestamp_us(t.first_timestamp_us);
    pt->set_last_timestamp_us(t.last_timestamp_us);
    pt->set_unit(t.unit);
  }
}

}  // namespace fmpc
