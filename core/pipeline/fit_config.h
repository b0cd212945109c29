// Fit configuration (FIT.json): every key optional, unknown keys are errors naming them; the
// stage-2 settings live under "stage2". Read by `groomlight fit --local` and by the daemon's
// workers, which then run the same stage runners (fit_job.h).
#pragma once

#include <filesystem>
#include <string>

#include "core/base/status.h"
#include "core/stage1/stage1_fit.h"
#include "core/stage2/stage2_fit.h"

namespace groomlight::pipeline {

/// Limits of FIT.json's values: each field's range is checked with the field named.
inline constexpr int kMaxVolumeSide = 64;
inline constexpr double kMaxVolumeTexels = 65536;
inline constexpr int kMaxBounces = 64;
inline constexpr int kMaxSamplesPerPixel = 4096;
inline constexpr uint64_t kMaxFitConfigBytes = uint64_t{1} << 20;

struct FitConfig {
    stage1::Stage1Options stage1;
    stage2::Stage2Options stage2;
};

/// `text` is the JSON; `source` names it in errors (a path, "spec.config_json").
Status ApplyFitConfigText(const std::string& text, const std::string& source, FitConfig& config);
Status ApplyFitConfigFile(const std::filesystem::path& path, FitConfig& config);

/// Every key of the configuration with its value (a JSON object that ApplyFitConfigText reads
/// back to the same configuration): what a bundle records to reproduce its fit.
std::string FitConfigToJson(const FitConfig& config);

}  // namespace groomlight::pipeline
