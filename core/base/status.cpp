#include "core/base/status.h"

#include "core/base/strings.h"

namespace groomlight {

Status Annotate(const Status& status, std::string_view context) {
    if (status.ok()) return status;
    return Status(status.code(), StrCat(context, status.message()));
}

int ExitCodeFor(const Status& status) {
    switch (status.code()) {
        case absl::StatusCode::kOk: return 0;
        case absl::StatusCode::kInvalidArgument:
        case absl::StatusCode::kOutOfRange:
        case absl::StatusCode::kDataLoss: return 2;
        case absl::StatusCode::kNotFound: return 3;
        default: return 1;
    }
}

}  // namespace groomlight
