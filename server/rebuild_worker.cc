#include "server/rebuild_worker.h"

#include <spdlog/spdlog.h>

#include <deque>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "server/call_auth.h"
#include "server/grpc_handoff.h"
#include "server/models_conversion.h"
#include "server/status_mapping.h"

namespace fmpc {
namespace {

using fmpc::v1::RebuildEvent;

// Owned by a shared_ptr held by itself (until OnDone) and by the build job: whichever lets go
// last frees it, so a build finishing after the client vanished never touches freed memory.
class RebuildReactor final : public grpc::ServerWriteReactor<RebuildEvent>,
                             public RebuildProgressSink {
 public:
  static constexpr std::size_t kMaxUnsent = 8;

  void Begin(std::shared_ptr<RebuildReactor> self) {
    absl::MutexLock lock(&mu_);
    self_ = std::move(self);
  }

  void Report(fmpc::v1::RebuildPhase phase, double fraction, const std::string& message) override {
    RebuildEvent event;
    event.mutable_progress()->set_phase(phase);
    event.mutable_progress()->set_fraction(fraction);
    event.mutable_progress()->set_message(message);
    {
      absl::MutexLock lock(&mu_);
      if (finishing_ || finished_) return;
      if (!unsent_.empty() && unsent_.back().has_progress() &&
          (unsent_.back().progress().phase() == phase || unsent_.size() >= kMaxUnsent)) {
        unsent_.back() = std::move(event);  // coalesce: the client only needs the latest
      } else {
        unsent_.push_back(std::move(event));
      }
    }
    Pump();
  }

  bool Cancelled() const override { return cancelled_.load(); }

  // The build's outcome, from the worker thread.
  void Complete(absl::StatusOr<fmpc::v1::BuildStatistics> result) {
    {
      absl::MutexLock lock(&mu_);
      if (finishing_ || finished_) return;
      finishing_ = true;
      if (result.ok()) {
        RebuildEvent event;
        *event.mutable_done() = *std::move(result);
        unsent_.push_back(std::move(event));
      } else {
        unsent_.clear();  // unsent progress is moot once the build failed
        final_status_ = result.status();
      }
    }
    Pump();
  }

  void Refuse(const absl::Status& status) {
    {
      absl::MutexLock lock(&mu_);
      finishing_ = true;
      unsent_.clear();
      final_status_ = status;
    }
    Pump();
  }

  void OnWriteDone(bool ok) override {
    AcquireFromGrpc(this);
    {
      absl::MutexLock lock(&mu_);
      writing_ = false;
      if (!ok) {
        // The client is gone; the build notices the flag and stops.
        cancelled_.store(true);
        unsent_.clear();
        finishing_ = true;
        if (final_status_.ok()) final_status_ = absl::CancelledError("rebuild: client went away");
      }
    }
    Pump();
  }

  void OnCancel() override { cancelled_.store(true); }

  void OnDone() override {
    AcquireFromGrpc(this);
    std::shared_ptr<RebuildReactor> self;  // destroyed after the lock is released
    absl::MutexLock lock(&mu_);
    self = std::move(self_);
  }

 private:
  // Starts the next write or the Finish, outside the mutex (gRPC may run reactions inline).
  void Pump() {
    enum { kNothing, kWrite, kFinish } action = kNothing;
    absl::Status status;
    {
      absl::MutexLock lock(&mu_);
      if (writing_ || finished_) return;
      if (!unsent_.empty()) {
        current_ = std::move(unsent_.front());
        unsent_.pop_front();
        writing_ = true;
        action = kWrite;
      } else if (finishing_) {
        finished_ = true;
        status = final_status_;
        action = kFinish;
      }
    }
    // current_ is only replaced while writing_ is false, so it is stable during the write.
    if (action != kNothing) ReleaseToGrpc(this);
    if (action == kWrite) StartWrite(&current_);
    if (action == kFinish) Finish(ToGrpcStatus(status));
  }

  std::atomic<bool> cancelled_{false};
  absl::Mutex mu_;
  std::shared_ptr<RebuildReactor> self_ ABSL_GUARDED_BY(mu_);
  std::deque<RebuildEvent> unsent_ ABSL_GUARDED_BY(mu_);
  RebuildEvent current_;
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool finishing_ ABSL_GUARDED_BY(mu_) = false;  // no more events will be queued
  bool finished_ ABSL_GUARDED_BY(mu_) = false;   // Finish called
  absl::Status final_status_ ABSL_GUARDED_BY(mu_);
};

absl::Status ValidateRebuild(const fmpc::v1::RebuildRuleSetRequest& r) {
  absl::Status name = CheckModelName(r.model(), "model");
  if (!name.ok()) return name;
  if (r.from_us() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("from_us: must be >= 0, got ", r.from_us()));
  }
  if (r.to_us() != 0 && r.to_us() <= r.from_us()) {
    return absl::InvalidArgumentError(
        absl::StrCat("to_us: must be > from_us (or 0 = up to the newest sample), got ", r.to_us(),
                     " <= ", r.from_us()));
  }
  if (!fmpc::v1::SimilarityMode_IsValid(r.mode_override())) {
    return absl::InvalidArgumentError(
        absl::StrCat("mode_override: unknown value ", r.mode_override()));
  }
  return absl::OkStatus();
}

}  // namespace

grpc::ServerWriteReactor<RebuildEvent>* StartRebuildReactor(
    const ServiceContext& context, grpc::CallbackServerContext* call,
    const fmpc::v1::RebuildRuleSetRequest* request) {
  auto reactor = std::make_shared<RebuildReactor>();
  reactor->Begin(reactor);
  absl::StatusOr<Principal> principal =
      AuthorizeCall(context, *call, Access::kAdmin, "Models.RebuildRuleSet");
  absl::Status status = principal.ok() ? ValidateRebuild(*request) : principal.status();
  if (status.ok()) {
    const ServiceContext* ctx = &context;
    status = context.rebuilds->TrySubmit([ctx, reactor, req = *request, who = principal->name] {
      if (reactor->Cancelled()) {
        reactor->Complete(absl::CancelledError("rebuild: cancelled before it started"));
        return;
      }
      spdlog::info("event=rebuild_started model={} client={} from_us={} to_us={}", req.model(), who,
                   req.from_us(), req.to_us());
      absl::StatusOr<fmpc::v1::BuildStatistics> result =
          ctx->rebuilds->builder()(*ctx, req, *reactor);
      if (result.ok()) {
        spdlog::info(
            "event=rebuild_done model={} version={} raw_rules={} fractal_rules={} seconds={:.3f}",
            req.model(), result->rule_set_version(), result->raw_rule_count(),
            result->fractal_rule_count(), result->build_seconds());
      } else {
        spdlog::warn("event=rebuild_failed model={} code={} message=\"{}\"", req.model(),
                     absl::StatusCodeToString(result.status().code()),
                     std::string(result.status().message()));
      }
      reactor->Complete(std::move(result));
    });
  }
  if (!status.ok()) reactor->Refuse(status);
  return reactor.get();
}

}  // namespace fmpc
