#include "server/model_refresher.h"

#include <spdlog/spdlog.h>

#include <string>

namespace fmpc {

ModelRefresher::ModelRefresher(ModelCache* cache, RuleSetRepository* repository,
                               absl::Duration period)
    : cache_(cache), repository_(repository), period_(period), thread_([this] { Run(); }) {}

ModelRefresher::~ModelRefresher() {
  stop_.Notify();
  thread_.join();
}

void ModelRefresher::Run() {
  int64_t failures_in_a_row = 0;
  while (!stop_.WaitForNotificationWithTimeout(period_)) {
    const absl::Status status = cache_->Refresh(*repository_);
    passes_.fetch_add(1);
    if (status.ok()) {
      if (failures_in_a_row > 0) {
        spdlog::info("event=model_refresh_recovered failures_before={}", failures_in_a_row);
      }
      failures_in_a_row = 0;
      continue;
    }
    if (failures_in_a_row++ == 0) {
      spdlog::warn(
          "event=model_refresh_failed code={} message=\"{}\" (models changed through other "
          "replicas are not seen until a refresh succeeds)",
          absl::StatusCodeToString(status.code()), std::string(status.message()));
    }
  }
}

}  // namespace fmpc
