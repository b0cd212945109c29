// capture.json as a user uploads it: parsed and validated without touching files; every input
// gives a report, never a crash, whatever its nesting, numbers or encoding.
#include <string>

#include "core/capture/manifest.h"
#include "fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    groomlight::capture::ManifestOptions options;
    options.check_files_exist = false;
    groomlight::capture::ManifestReport report;
    auto capture = groomlight::capture::ParseCaptureManifest(text, "/nonexistent-capture", options, report);
    if (capture) (void)groomlight::capture::CaptureManifestToJson(*capture);
    return 0;
}
