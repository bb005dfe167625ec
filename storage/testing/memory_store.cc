#include "storage/testing/memory_store.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "core/base/status_macros.h"

namespace fmpc {
namespace {

int64_t NowUs() { return absl::ToUnixMicros(absl::Now()); }

absl::string_view View(std::string_view s) { return {s.data(), s.size()}; }

}  // namespace

void MemoryStore::FailWritesWith(absl::Status status) {
  absl::MutexLock lock(&mu_);
  fail_writes_ = std::move(status);
}

MemoryStore::Tag& MemoryStore::TagFor(const std::string& name, int64_t now_us) {
  auto [it, inserted] = tags_.try_emplace(name);
  if (inserted) it->second.created_us = now_us;
  return it->second;
}

absl::StatusOr<IngestResult> MemoryStore::Ingest(std::vector<SampleBatch> batches) {
  IngestResult result = PrepareBatches(batches);
  absl::MutexLock lock(&mu_);
  FMPC_RETURN_IF_ERROR(fail_writes_);
  const int64_t now_us = NowUs();
  for (const SampleBatch& batch : batches) {
    for (const HistorianSample& s : batch.samples) {
      Tag& tag = TagFor(s.tag, now_us);
      const StoredPoint point{s.timestamp_us, s.value, s.quality};
      auto [it, inserted] = tag.points.try_emplace(s.timestamp_us, point);
      if (inserted) {
        ++result.accepted;
      } else if (batch.duplicate_policy == DuplicatePolicy::kReplace) {
        it->second = point;
        ++result.replaced;
      } else {
        ++result.kept_first_skipped;
      }
    }
  }
  return result;
}

void MemoryStore::IngestAsync(std::vector<SampleBatch> batches,
                              std::function<void(absl::StatusOr<IngestResult>)> done) {
  done(Ingest(std::move(batches)));
}

absl::StatusOr<std::vector<TagSeries>> MemoryStore::Query(const SampleQuery& query) {
  FMPC_RETURN_IF_ERROR(ValidateQuery(query));
  absl::MutexLock lock(&mu_);
  std::vector<TagSeries> out;
  for (size_t i = 0; i < query.tags.size(); ++i) {
    auto it = tags_.find(query.tags[i]);
    if (it == tags_.end()) {
      return absl::NotFoundError(absl::StrCat("tags[", i, "]: unknown tag '", query.tags[i], "'"));
    }
    TagSeries series;
    series.tag = query.tags[i];
    const auto& points = it->second.points;
    auto lo = points.lower_bound(query.from_us);
    auto hi = query.to_us == 0 ? points.end() : points.lower_bound(query.to_us);
    auto take = [&](const StoredPoint& p) { return AppendQueryPoint(query, p, series); };
    if (query.order == SampleOrder::kAscending) {
      for (auto p = lo; p != hi && take(p->second); ++p) {
      }
    } else {
      for (auto p = hi; p != lo && take(std::prev(p)->second); --p) {
      }
    }
    out.push_back(std::move(series));
  }
  return out;
}

absl::StatusOr<std::vector<TagInfo>> MemoryStore::ListTags(std::string_view prefix) {
  absl::MutexLock lock(&mu_);
  std::vector<TagInfo> out;
  for (const auto& [name, tag] : tags_) {
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    TagInfo info{name, tag.unit, tag.created_us, 0, 0};
    if (!tag.points.empty()) {
      info.first_timestamp_us = tag.points.begin()->first;
      info.last_timestamp_us = tag.points.rbegin()->first;
    }
    out.push_back(std::move(info));
  }
  return out;
}

absl::Status MemoryStore::SetTagUnit(std::string_view tag, std::string_view unit) {
  FMPC_RETURN_IF_ERROR(ValidateTag(tag));
  absl::MutexLock lock(&mu_);
  FMPC_RETURN_IF_ERROR(fail_writes_);
  Tag& t = TagFor(std::string(tag), NowUs());
  if (!unit.empty()) t.unit = std::string(unit);
  return absl::OkStatus();
}

absl::StatusOr<MemoryStore::Model*> MemoryStore::FindModel(std::string_view name) {
  auto it = models_.find(name);
  if (it == models_.end()) {
    return absl::NotFoundError(absl::StrCat("model: no model named '", View(name), "'"));
  }
  return &it->second;
}

absl::StatusOr<ModelRecord> MemoryStore::CreateModel(std::string_view name, std::string_view spec,
                                                     const std::vector<TagUnit>& tags) {
  FMPC_RETURN_IF_ERROR(ValidateNewModel(name, tags));
  absl::MutexLock lock(&mu_);
  FMPC_RETURN_IF_ERROR(fail_writes_);
  if (models_.find(name) != models_.end()) {
    return absl::AlreadyExistsError(absl::StrCat("name: model '", View(name), "' already exists"));
  }
  const int64_t now_us = NowUs();
  Model& m = models_[std::string(name)];
  m.record = ModelRecord{std::string(name), std::string(spec), now_us, now_us, 0};
  for (const TagUnit& t : tags) {
    Tag& tag = TagFor(t.tag, now_us);
    if (!t.unit.empty()) tag.unit = t.unit;
  }
  return m.record;
}

absl::StatusOr<ModelRecord> MemoryStore::GetModel(std::string_view name) {
  absl::MutexLock lock(&mu_);
  FMPC_ASSIGN_OR_RETURN(Model * m, FindModel(name));
  return m->record;
}

absl::StatusOr<std::vector<ModelRecord>> MemoryStore::ListModels() {
  absl::MutexLock lock(&mu_);
  std::vector<ModelRecord> out;
  for (const auto& [name, m] : models_) out.push_back(m.record);
  return out;
}

absl::StatusOr<int64_t> MemoryStore::DeleteModel(std::string_view name) {
  absl::MutexLock lock(&mu_);
  FMPC_RETURN_IF_ERROR(fail_writes_);
  FMPC_ASSIGN_OR_RETURN(Model * m, FindModel(name));
  const auto deleted = static_cast<int64_t>(m->rule_sets.size());
  models_.erase(models_.find(name));
  return deleted;
}

absl::StatusOr<RuleSetInfo> MemoryStore::AddRuleSet(std::string_view model, const NewRuleSet& set,
                                                    bool activate) {
  absl::MutexLock lock(&mu_);
  FMPC_RETURN_IF_ERROR(fail_writes_);
  FMPC_ASSIGN_OR_RETURN(Model * m, FindModel(model));
  RuleSet stored;
  RuleSetInfo& info = stored.info;
  info = InfoOfNewRuleSet(model, set, NowUs());
  info.version = m->rule_sets.empty() ? 1 : m->rule_sets.rbegin()->first + 1;
  stored.r_blob = set.r_blob;
  stored.s_blob = set.s_blob;
  stored.arx_blob = set.arx_blob;
  stored.lmn_blob = set.lmn_blob;
  const int64_t version = info.version;
  m->rule_sets.emplace(version, stored);
  if (activate) {
    m->history.push_back(version);
    m->record.active_version = version;
    m->record.updated_us = info.created_us;
  }
  RuleSetInfo result = stored.info;
  result.active = activate;
  return result;
}

absl::StatusOr<std::vector<RuleSetInfo>> MemoryStore::ListRuleSets(std::string_view model) {
  absl::MutexLock lock(&mu_);
  FMPC_ASSIGN_OR_RETURN(Model * m, FindModel(model));
  std::vector<RuleSetInfo> out;
  for (auto it = m->rule_sets.rbegin(); it != m->rule_sets.rend(); ++it) {
    RuleSetInfo info = it->second.info;
    info.active = it->first == m->record.active_version;
    out.push_back(std::move(info));
  }
  return out;
}

absl::StatusOr<RuleSet> MemoryStore::GetRuleSet(std::string_view model, int64_t version) {
  if (version < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("version: must be >= 0 (0 = active), got ", version));
  }
  absl::MutexLock lock(&mu_);
  FMPC_ASSIGN_OR_RETURN(Model * m, FindModel(model));
  int64_t wanted = version;
  if (wanted == 0) {
    if (m->record.active_version == 0) {
      return absl::FailedPreconditionError(
          absl::StrCat("model '", View(model), "': no active rule set"));
    }
    wanted = m->record.active_version;
  }
  auto it = m->rule_sets.find(wanted);
  if (it == m->rule_sets.end()) {
    return absl::NotFoundError(
        absl::StrCat("version: model '", View(model), "' has no rule-set version ", wanted));
  }
  RuleSet out = it->second;
  out.info.active = wanted == m->record.active_version;
  return out;
}

absl::StatusOr<Activation> MemoryStore::ActivateRuleSet(std::string_view model, int64_t version) {
  if (version < 1) {
    return absl::InvalidArgumentError(absl::StrCat("version: must be >= 1, got ", version));
  }
  absl::MutexLock lock(&mu_);
  FMPC_RETURN_IF_ERROR(fail_writes_);
  FMPC_ASSIGN_OR_RETURN(Model * m, FindModel(model));
  if (m->rule_sets.find(version) == m->rule_sets.end()) {
    return absl::NotFoundError(
        absl::StrCat("version: model '", View(model), "' has no rule-set version ", version));
  }
  const Activation result{version, m->record.active_version};
  if (m->record.active_version != version) {
    m->history.push_back(version);
    m->record.active_version = version;
    m->record.updated_us = NowUs();
  }
  return result;
}

absl::StatusOr<Activation> MemoryStore::RollbackRuleSet(std::string_view model) {
  absl::MutexLock lock(&mu_);
  FMPC_RETURN_IF_ERROR(fail_writes_);
  FMPC_ASSIGN_OR_RETURN(Model * m, FindModel(model));
  if (m->history.size() < 2) {
    return absl::FailedPreconditionError(
        absl::StrCat("model '", View(model), "': no earlier activation to roll back to"));
  }
  const int64_t previous = m->record.active_version;
  m->history.pop_back();
  m->record.active_version = m->history.back();
  m->record.updated_us = NowUs();
  return Activation{m->record.active_version, previous};
}

}  // namespace fmpc
