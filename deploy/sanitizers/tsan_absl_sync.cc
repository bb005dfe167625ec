// TSan builds only (FMPC_SANITIZE=thread): teaches ThreadSanitizer the happens-before edges of
// absl::Mutex and absl::CondVar.
//
// Why: Debian's libabsl_synchronization.so is not built with -fsanitize=thread, so the atomic
// operations inside Mutex::Lock/Unlock are invisible to TSan and every piece of data guarded by
// an absl::Mutex is reported as a race (a false positive: checked with a two-thread counter
// under absl::MutexLock). gRPC's gpr_mu is an absl::Mutex too. Rather than suppressing those
// reports (which would hide real races in the project's code), this file interposes the
// out-of-line Mutex/CondVar entry points: the executable's definitions win over the shared
// library's (calls from inside libabsl and libgrpc go through the PLT and are interposed too),
// each forwards to the real function found with dlsym(RTLD_NEXT) and adds
//   __tsan_acquire(mu) after the lock is taken, __tsan_release(mu) before it may be dropped.
// Conditions (LockWhen, Await) are evaluated by absl with the lock held, so they are wrapped to
// acquire first. Reader unlocks release too: this also orders reader→reader, which can only hide
// a race, never invent one. Linked into every target of a TSan build by cmake/FmpcHelpers.cmake.
#include <dlfcn.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/time.h"

extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);

#define FMPC_TSAN_STR2(x) #x
#define FMPC_TSAN_STR(x) FMPC_TSAN_STR2(x)

namespace {

// The Itanium mangling of absl::<inline namespace>::<rest>, e.g. rest = "5Mutex4LockEv";
// qualifier "K" for a const member function.
std::string Mangled(const char* rest, const char* qualifier) {
  const char* ns = FMPC_TSAN_STR(ABSL_OPTION_INLINE_NAMESPACE_NAME);
  return std::string("_ZN") + qualifier + "4absl" + std::to_string(std::strlen(ns)) + ns + rest;
}

template <typename Fn>
Fn Real(const char* rest, const char* qualifier = "") {
  const std::string name = Mangled(rest, qualifier);
  void* sym = dlsym(RTLD_NEXT, name.c_str());
  if (sym == nullptr) {
    std::fprintf(stderr, "tsan_absl_sync: %s not found in the absl library\n", name.c_str());
    std::abort();
  }
  return reinterpret_cast<Fn>(sym);
}

struct WrappedCondition {
  const absl::Condition* cond;
  void* mu;
};

// absl evaluates a waiter's condition on whichever thread holds the mutex at the time, often
// the unlocking one inside UnlockSlow. So: the waiter releases its WrappedCondition before
// handing it over (Wrap) and the evaluator acquires it; the evaluation reads guarded data
// under the mutex, so it is ordered after the last holder (acquire) and before the next one
// (release), like any critical section. Without the two release points TSan reported
// SolverThread::ReadyLocked vs Post and the Notification in storage's writer.
bool EvalAfterAcquire(void* arg) {
  __tsan_acquire(arg);
  auto* w = static_cast<WrappedCondition*>(arg);
  __tsan_acquire(w->mu);
  const bool r = w->cond->Eval();
  __tsan_release(w->mu);
  return r;
}

WrappedCondition* Wrap(WrappedCondition* w) {
  __tsan_release(w);
  return w;
}

}  // namespace

namespace absl {
ABSL_NAMESPACE_BEGIN

void Mutex::Lock() {
  static const auto real = Real<void (*)(Mutex*)>("5Mutex4LockEv");
  real(this);
  __tsan_acquire(this);
}
void Mutex::ReaderLock() {
  static const auto real = Real<void (*)(Mutex*)>("5Mutex10ReaderLockEv");
  real(this);
  __tsan_acquire(this);
}
bool Mutex::TryLock() {
  static const auto real = Real<bool (*)(Mutex*)>("5Mutex7TryLockEv");
  const bool held = real(this);
  if (held) __tsan_acquire(this);
  return held;
}
bool Mutex::ReaderTryLock() {
  static const auto real = Real<bool (*)(Mutex*)>("5Mutex13ReaderTryLockEv");
  const bool held = real(this);
  if (held) __tsan_acquire(this);
  return held;
}
void Mutex::Unlock() {
  static const auto real = Real<void (*)(Mutex*)>("5Mutex6UnlockEv");
  __tsan_release(this);
  real(this);
}
void Mutex::ReaderUnlock() {
  static const auto real = Real<void (*)(Mutex*)>("5Mutex12ReaderUnlockEv");
  __tsan_release(this);
  real(this);
}

void Mutex::LockWhen(const Condition& cond) {
  static const auto real =
      Real<void (*)(Mutex*, const Condition&)>("5Mutex8LockWhenERKNS0_9ConditionE");
  WrappedCondition w{&cond, this};
  real(this, Condition(&EvalAfterAcquire, Wrap(&w)));
  __tsan_acquire(this);
}
void Mutex::ReaderLockWhen(const Condition& cond) {
  static const auto real =
      Real<void (*)(Mutex*, const Condition&)>("5Mutex14ReaderLockWhenERKNS0_9ConditionE");
  WrappedCondition w{&cond, this};
  real(this, Condition(&EvalAfterAcquire, Wrap(&w)));
  __tsan_acquire(this);
}
bool Mutex::LockWhenWithTimeout(const Condition& cond, Duration timeout) {
  static const auto real = Real<bool (*)(Mutex*, const Condition&, Duration)>(
      "5Mutex19LockWhenWithTimeoutERKNS0_9ConditionENS0_8DurationE");
  WrappedCondition w{&cond, this};
  const bool r = real(this, Condition(&EvalAfterAcquire, Wrap(&w)), timeout);
  __tsan_acquire(this);
  return r;
}
bool Mutex::LockWhenWithDeadline(const Condition& cond, Time deadline) {
  static const auto real = Real<bool (*)(Mutex*, const Condition&, Time)>(
      "5Mutex20LockWhenWithDeadlineERKNS0_9ConditionENS0_4TimeE");
  WrappedCondition w{&cond, this};
  const bool r = real(this, Condition(&EvalAfterAcquire, Wrap(&w)), deadline);
  __tsan_acquire(this);
  return r;
}
void Mutex::Await(const Condition& cond) {
  static const auto real =
      Real<void (*)(Mutex*, const Condition&)>("5Mutex5AwaitERKNS0_9ConditionE");
  WrappedCondition w{&cond, this};
  __tsan_release(this);
  real(this, Condition(&EvalAfterAcquire, Wrap(&w)));
  __tsan_acquire(this);
}
bool Mutex::AwaitWithTimeout(const Condition& cond, Duration timeout) {
  static const auto real = Real<bool (*)(Mutex*, const Condition&, Duration)>(
      "5Mutex16AwaitWithTimeoutERKNS0_9ConditionENS0_8DurationE");
  WrappedCondition w{&cond, this};
  __tsan_release(this);
  const bool r = real(this, Condition(&EvalAfterAcquire, Wrap(&w)), timeout);
  __tsan_acquire(this);
  return r;
}
bool Mutex::AwaitWithDeadline(const Condition& cond, Time deadline) {
  static const auto real = Real<bool (*)(Mutex*, const Condition&, Time)>(
      "5Mutex17AwaitWithDeadlineERKNS0_9ConditionENS0_4TimeE");
  WrappedCondition w{&cond, this};
  __tsan_release(this);
  const bool r = real(this, Condition(&EvalAfterAcquire, Wrap(&w)), deadline);
  __tsan_acquire(this);
  return r;
}

void CondVar::Wait(Mutex* mu) {
  static const auto real = Real<void (*)(CondVar*, Mutex*)>("7CondVar4WaitEPNS0_5MutexE");
  __tsan_release(mu);
  real(this, mu);
  __tsan_acquire(mu);
}
bool CondVar::WaitWithTimeout(Mutex* mu, Duration timeout) {
  static const auto real = Real<bool (*)(CondVar*, Mutex*, Duration)>(
      "7CondVar15WaitWithTimeoutEPNS0_5MutexENS0_8DurationE");
  __tsan_release(mu);
  const bool r = real(this, mu, timeout);
  __tsan_acquire(mu);
  return r;
}
bool CondVar::WaitWithDeadline(Mutex* mu, Time deadline) {
  static const auto real =
      Real<bool (*)(CondVar*, Mutex*, Time)>("7CondVar16WaitWithDeadlineEPNS0_5MutexENS0_4TimeE");
  __tsan_release(mu);
  const bool r = real(this, mu, deadline);
  __tsan_acquire(mu);
  return r;
}

// Notification: its already-notified fast path is an atomic load inside the library, so order
// Notify before every wait that returns notified, keyed on the Notification's address.
void Notification::Notify() {
  static const auto real = Real<void (*)(Notification*)>("12Notification6NotifyEv");
  __tsan_release(this);
  real(this);
}
void Notification::WaitForNotification() const {
  static const auto real =
      Real<void (*)(const Notification*)>("12Notification19WaitForNotificationEv", "K");
  real(this);
  __tsan_acquire(const_cast<Notification*>(this));
}
bool Notification::WaitForNotificationWithTimeout(Duration timeout) const {
  static const auto real = Real<bool (*)(const Notification*, Duration)>(
      "12Notification30WaitForNotificationWithTimeoutENS0_8DurationE", "K");
  const bool notified = real(this, timeout);
  if (notified) __tsan_acquire(const_cast<Notification*>(this));
  return notified;
}
bool Notification::WaitForNotificationWithDeadline(Time deadline) const {
  static const auto real = Real<bool (*)(const Notification*, Time)>(
      "12Notification31WaitForNotificationWithDeadlineENS0_4TimeE", "K");
  const bool notified = real(this, deadline);
  if (notified) __tsan_acquire(const_cast<Notification*>(this));
  return notified;
}

ABSL_NAMESPACE_END
}  // namespace absl
