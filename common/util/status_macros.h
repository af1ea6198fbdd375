#ifndef TAACO_COMMON_UTIL_STATUS_MACROS_H_
#define TAACO_COMMON_UTIL_STATUS_MACROS_H_

#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

// Returns the absl::Status of `expr` from the enclosing function unless it
// is OK.
#define RETURN_IF_ERROR(expr)                                       \
  do {                                                              \
    if (::absl::Status taaco_status_ = (expr); !taaco_status_.ok()) \
      return taaco_status_;                                         \
  } while (false)

// Evaluates `expr` (an absl::StatusOr<T>); returns its status from the
// enclosing function on error, else moves its value into `lhs`, which may
// be a declaration ("auto x") or an existing variable.
#define ASSIGN_OR_RETURN(lhs, expr) \
  TAACO_ASSIGN_OR_RETURN_IMPL_(     \
      TAACO_STATUS_MACROS_CONCAT_(taaco_statusor_, __LINE__), lhs, expr)

#define TAACO_ASSIGN_OR_RETURN_IMPL_(statusor, lhs, expr)  \
  auto statusor = (expr);                                  \
  if (!statusor.ok()) return std::move(statusor).status(); \
  lhs = *std::move(statusor)

#define TAACO_STATUS_MACROS_CONCAT_(a, b) TAACO_STATUS_MACROS_CONCAT_IMPL_(a, b)
#define TAACO_STATUS_MACROS_CONCAT_IMPL_(a, b) a##b

#endif  // TAACO_COMMON_UTIL_STATUS_MACROS_H_
