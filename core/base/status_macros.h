// Status propagation helpers. Debian's abseil (20220623) does not ship RETURN_IF_ERROR or
// ASSIGN_OR_RETURN, so the project defines them once, here, for every folder to use.
#ifndef FMPC_CORE_BASE_STATUS_MACROS_H_
#define FMPC_CORE_BASE_STATUS_MACROS_H_

#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

// Evaluates `expr` (an absl::Status); returns it from the enclosing function unless it is OK.
#define FMPC_RETURN_IF_ERROR(expr)               \
  do {                                           \
    ::absl::Status fmpc_status_ = (expr);        \
    if (!fmpc_status_.ok()) return fmpc_status_; \
  } while (false)

#define FMPC_STATUS_CONCAT_INNER_(a, b) a##b
#define FMPC_STATUS_CONCAT_(a, b) FMPC_STATUS_CONCAT_INNER_(a, b)

// FMPC_ASSIGN_OR_RETURN(lhs, expr): evaluates `expr` (an absl::StatusOr<T>); on error returns its
// status, otherwise moves the value into `lhs` (which may be a declaration: `auto x`).
#define FMPC_ASSIGN_OR_RETURN(lhs, expr) \
  FMPC_ASSIGN_OR_RETURN_IMPL_(FMPC_STATUS_CONCAT_(fmpc_statusor_, __LINE__), lhs, expr)

#define FMPC_ASSIGN_OR_RETURN_IMPL_(statusor, lhs, expr)   \
  auto statusor = (expr);                                  \
  if (!statusor.ok()) return std::move(statusor).status(); \
  lhs = std::move(statusor).value()

#endif  // FMPC_CORE_BASE_STATUS_MACROS_H_
