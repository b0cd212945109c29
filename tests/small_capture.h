// The `small` synthetic capture of the slow tests: the ctest fixture small_capture makes it once
// per run; a test binary run by hand makes it here when it is missing.
#pragma once

#include <filesystem>

#include "core/base/status.h"
#include "core/capture/manifest.h"
#include "core/synth/synthesize.h"

namespace groomlight::tests {

inline StatusOr<capture::Capture> SmallCapture() {
    const std::filesystem::path dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "small";
    GROOMLIGHT_RETURN_IF_ERROR(synth::EnsurePresetCapture("small", dir, GROOMLIGHT_SHARED_DATA));
    return capture::LoadCapture(dir);
}

}  // namespace groomlight::tests
