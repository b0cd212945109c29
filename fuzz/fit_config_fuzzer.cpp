// FIT.json as a job's spec.config_json: every field is read with its range checked, and a
// configuration that is accepted writes itself back to the same text.
#include <cstdlib>
#include <string>

#include "core/pipeline/fit_config.h"
#include "fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    groomlight::pipeline::FitConfig config;
    if (!groomlight::pipeline::ApplyFitConfigText(text, "fuzz", config).ok()) return 0;
    const std::string written = groomlight::pipeline::FitConfigToJson(config);
    groomlight::pipeline::FitConfig again;
    if (!groomlight::pipeline::ApplyFitConfigText(written, "written", again).ok() ||
        groomlight::pipeline::FitConfigToJson(again) != written)
        std::abort();  // an accepted configuration must read back to itself
    return 0;
}
