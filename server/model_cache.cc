#include "server/model_cache.h"

#include <spdlog/spdlog.h>

#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "server/models_conversion.h"

namespace fmpc {

absl::StatusOr<fmpc::v1::ModelSpec> ParseStoredSpec(const ModelRecord& record) {
  fmpc::v1::ModelSpec spec;
  if (!spec.ParseFromString(record.spec)) {
    return absl::InternalError(
        absl::StrCat("model '", record.name, "': stored spec does not parse"));
  }
  return spec;
}

std::shared_ptr<const LoadedModel> ModelCache::Get(const std::string& name) const {
  absl::MutexLock lock(&mu_);
  auto it = models_.find(name);
  return it == models_.end() ? nullptr : it->second;
}

absl::StatusOr<std::shared_ptr<const LoadedModel>> ModelCache::Build(RuleSetRepository& repository,
                                                                     const ModelRecord& record,
                                                                     int64_t version) const {
  auto model = std::make_shared<LoadedModel>();
  FMPC_ASSIGN_OR_RETURN(model->spec, ParseStoredSpec(record));
  model->updated_us = record.updated_us;
  if (version == 0) return std::shared_ptr<const LoadedModel>(std::move(model));
  FMPC_ASSIGN_OR_RETURN(RuleSet set, repository.GetRuleSet(record.name, version));
  model->rule_set_version = set.info.version;
  // A spec the pipeline cannot read is published like a set that cannot be decoded.
  absl::StatusOr<ModelDefinition> definition = ToModelDefinition(model->spec, max_horizon_);
  if (!definition.ok()) {
    model->load_error = std::string(definition.status().message());
    return std::shared_ptr<const LoadedModel>(std::move(model));
  }
  model->definition = *std::move(definition);
  absl::StatusOr<StoredPredictors> predictor = factory_(model->definition, set);
  if (predictor.ok()) {
    model->predictor = std::move(predictor->served);
    model->baseline = std::move(predictor->baseline);
  } else {
    model->load_error = std::string(predictor.status().message());
  }
  return std::shared_ptr<const LoadedModel>(std::move(model));
}

absl::Status ModelCache::Reload(RuleSetRepository& repository, const std::string& name) {
  absl::StatusOr<ModelRecord> record = repository.GetModel(name);
  if (absl::IsNotFound(record.status())) {
    Erase(name);
    return absl::OkStatus();
  }
  FMPC_RETURN_IF_ERROR(record.status());
  FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const LoadedModel> model,
                        Build(repository, *record, record->active_version));
  if (!model->load_error.empty()) {
    spdlog::warn("event=rule_set_load_failed model={} version={} reason=\"{}\"", name,
                 model->rule_set_version, model->load_error);
  }
  Put(name, std::move(model));
  return absl::OkStatus();
}

absl::Status ModelCache::LoadAll(RuleSetRepository& repository) {
  FMPC_ASSIGN_OR_RETURN(std::vector<ModelRecord> records, repository.ListModels());
  for (const ModelRecord& record : records) {
    FMPC_RETURN_IF_ERROR(Reload(repository, record.name));
  }
  return absl::OkStatus();
}

absl::Status ModelCache::Refresh(RuleSetRepository& repository) {
  // Taken before the list is read: whatever is published after this point is at least as new as
  // the list, and Replace leaves it alone.
  const std::map<std::string, std::shared_ptr<const LoadedModel>> before = Snapshots();
  FMPC_ASSIGN_OR_RETURN(std::vector<ModelRecord> records, repository.ListModels());
  absl::Status first_error;
  std::set<std::string> listed;
  for (const ModelRecord& record : records) {
    listed.insert(record.name);
    const auto it = before.find(record.name);
    const std::shared_ptr<const LoadedModel> cached = it == before.end() ? nullptr : it->second;
    if (cached != nullptr && cached->rule_set_version == record.active_version &&
        cached->updated_us == record.updated_us) {
      continue;
    }
    absl::StatusOr<std::shared_ptr<const LoadedModel>> model =
        Build(repository, record, record.active_version);
    if (!model.ok()) {
      // NOT_FOUND: deleted since the list was read; the next Refresh erases it.
      if (!absl::IsNotFound(model.status()) && first_error.ok()) first_error = model.status();
      continue;
    }
    if (!(*model)->load_error.empty()) {
      spdlog::warn("event=rule_set_load_failed model={} version={} reason=\"{}\"", record.name,
                   (*model)->rule_set_version, (*model)->load_error);
    }
    if (Replace(record.name, cached, *std::move(model))) {
      spdlog::info("event=model_refreshed model={} version={}", record.name, record.active_version);
    }
  }
  for (const auto& [name, cached] : before) {
    if (listed.count(name) == 0 && Replace(name, cached, nullptr)) {
      spdlog::info("event=model_refreshed model={} deleted=true", name);
    }
  }
  return first_error;
}

absl::StatusOr<std::shared_ptr<const LoadedModel>> ModelCache::LoadVersion(
    RuleSetRepository& repository, const std::string& name, int64_t version) const {
  FMPC_ASSIGN_OR_RETURN(ModelRecord record, repository.GetModel(name));
  return Build(repository, record, version);
}

void ModelCache::Put(const std::string& name, std::shared_ptr<const LoadedModel> model) {
  std::shared_ptr<const LoadedModel> old;
  {
    absl::MutexLock lock(&mu_);
    old = std::exchange(models_[name], std::move(model));
  }
  // `old` is released here, outside the lock: freeing a large rule set must not stall readers.
}

void ModelCache::Erase(const std::string& name) {
  std::shared_ptr<const LoadedModel> old;
  {
    absl::MutexLock lock(&mu_);
    auto it = models_.find(name);
    if (it == models_.end()) return;
    old = std::move(it->second);
    models_.erase(it);
  }
}

bool ModelCache::Replace(const std::string& name,
                         const std::shared_ptr<const LoadedModel>& expected,
                         std::shared_ptr<const LoadedModel> model) {
  std::shared_ptr<const LoadedModel> old;
  {
    absl::MutexLock lock(&mu_);
    auto it = models_.find(name);
    const LoadedModel* current = it == models_.end() ? nullptr : it->second.get();
    if (current != expected.get()) return false;
    if (model == nullptr) {
      if (it == models_.end()) return false;
      old = std::move(it->second);
      models_.erase(it);
    } else {
      old = std::exchange(models_[name], std::move(model));
    }
  }
  return true;
}

std::map<std::string, std::shared_ptr<const LoadedModel>> ModelCache::Snapshots() const {
  absl::MutexLock lock(&mu_);
  return models_;
}

int ModelCache::size() const {
  absl::MutexLock lock(&mu_);
  return static_cast<int>(models_.size());
}

std::vector<std::pair<std::string, int64_t>> ModelCache::ActiveVersions() const {
  absl::MutexLock lock(&mu_);
  std::vector<std::pair<std::string, int64_t>> out;
  out.reserve(models_.size());
  for (const auto& [name, model] : models_) out.emplace_back(name, model->rule_set_version);
  return out;
}

}  // namespace fmpc
