#ifndef FMPC_SERVER_GRPC_HANDOFF_H_
#define FMPC_SERVER_GRPC_HANDOFF_H_

// gRPC's callback API runs a reactor's next callback (OnReadDone, OnWriteDone, OnDone, ...) on
// whichever of its threads completes the operation the reactor started, and it orders the two
// with its own atomics. Debian's libgrpc is not built with ThreadSanitizer, so TSan cannot see
// that order: it reports the reactor's fields, and its deletion in OnDone, as races between the
// thread that called StartRead/StartWrite/Finish and the one that runs the callback. These two
// calls state the order gRPC guarantees, on the reactor's address; they compile to nothing
// without TSan. They never add an order gRPC does not give: a release goes right before a
// hand-off to gRPC, an acquire first thing in a callback that hand-off leads to.

// FMPC_SANITIZE_thread: defined by cmake/FmpcHelpers.cmake in FMPC_SANITIZE=thread builds.
#if defined(FMPC_SANITIZE_thread)
#include <sanitizer/tsan_interface.h>
#endif

namespace fmpc {

// Call right before handing `reactor` to gRPC (StartRead, StartWrite, Finish).
inline void ReleaseToGrpc(const void* reactor) {
#if defined(FMPC_SANITIZE_thread)
  __tsan_release(const_cast<void*>(reactor));
#else
  (void)reactor;
#endif
}

// Call first thing in a reactor callback that gRPC runs.
inline void AcquireFromGrpc(const void* reactor) {
#if defined(FMPC_SANITIZE_thread)
  __tsan_acquire(const_cast<void*>(reactor));
#else
  (void)reactor;
#endif
}

}  // namespace fmpc

#endif  // FMPC_SERVER_GRPC_HANDOFF_H_
