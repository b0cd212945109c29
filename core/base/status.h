// Error-handling convention for all of GroomLight (style.md section 3.3, choice A).
//
// Functions that can fail because of their input or the environment return absl::Status or
// absl::StatusOr<T>; the message names the object and the fact ("strand file 'x.hair': byte
// offset 128: expected ..."). Our code does not throw; exceptions from third-party libraries are
// caught in the adapter that calls them. Hot kernels return values only and count non-finite
// results instead of failing.
#pragma once

#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace groomlight {

using absl::Status;
using absl::StatusOr;

#define GROOMLIGHT_CONCAT_INNER(a, b) a##b
#define GROOMLIGHT_CONCAT(a, b) GROOMLIGHT_CONCAT_INNER(a, b)

/// Returns from the enclosing function when `expr` yields a non-OK status.
#define GROOMLIGHT_RETURN_IF_ERROR(expr)                         \
    do {                                                         \
        ::absl::Status _groomlight_status = (expr);              \
        if (!_groomlight_status.ok()) return _groomlight_status; \
    } while (0)

#define GROOMLIGHT_ASSIGN_OR_RETURN_IMPL(tmp, lhs, rexpr) \
    auto tmp = (rexpr);                                   \
    if (!tmp.ok()) return tmp.status();                   \
    lhs = std::move(*tmp)

/// `GROOMLIGHT_ASSIGN_OR_RETURN(auto x, MakeX());` unwraps a StatusOr or returns its error.
#define GROOMLIGHT_ASSIGN_OR_RETURN(lhs, rexpr) \
    GROOMLIGHT_ASSIGN_OR_RETURN_IMPL(GROOMLIGHT_CONCAT(_groomlight_or_, __LINE__), lhs, rexpr)

/// Prefixes a status message with context, keeping its code ("capture 'dir': " + message).
Status Annotate(const Status& status, std::string_view context);

/// The same for a value or its error.
template <typename T>
StatusOr<T> Annotate(StatusOr<T> result, std::string_view context) {
    if (!result.ok()) return Annotate(result.status(), context);
    return result;
}

/// Process exit code for a status, used by the command-line tools:
/// 0 OK, 2 invalid argument, 3 not found, 1 anything else.
int ExitCodeFor(const Status& status);

}  // namespace groomlight
