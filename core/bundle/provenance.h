// What a bundle records so that a lab can reproduce it: the digest of the capture it was
// fitted on (the manifest and every file it names), the software that fitted it, and the
// fit's whole configuration (written by the pipeline).
#pragma once

#include <string>

#include "core/base/status.h"
#include "core/capture/manifest.h"

namespace groomlight::bundle {

/// SHA-256 over the capture's canonical manifest and, in path order, each file it names with
/// that file's own digest: equal for two copies of a capture, different if any byte differs.
StatusOr<std::string> CaptureDigest(const capture::Capture& capture);

/// "groomlight VERSION (git DESCRIBE)", baked in at configure time.
std::string SoftwareVersion();

}  // namespace groomlight::bundle
