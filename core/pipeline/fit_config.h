// Fit configuration (FIT.json): every key optional, unknown keys are errors naming them; the
// stage-2 settings live under "stage2", what a cluster scheduler gives the fit under "resources". Read by `groomlight fit --local` and by the daemon's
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

/// Where a scheduler runs the fit (the daemon's Slurm executor); a local fit ignores it, and it
/// never changes the result: any number of ranks fits the same bundle.
struct ClusterResources {
    int nodes = 1;
    int tasks = 1;  ///< MPI ranks over the nodes
    std::string partition;  ///< "" = the daemon's default, else the cluster's
    std::string time_limit;  ///< Slurm's forms: MINUTES, H:MM:SS, D-HH:MM..., "" = the partition's
};

struct FitConfig {
    stage1::Stage1Options stage1;
    stage2::Stage2Options stage2;
    ClusterResources resources;
};

/// `text` is the JSON; `source` names it in errors (a path, "spec.config_json").
Status ApplyFitConfigText(const std::string& text, const std::string& source, FitConfig& config);
Status ApplyFitConfigFile(const std::filesystem::path& path, FitConfig& config);

/// Every key of the configuration with its value (a JSON object that ApplyFitConfigText reads
/// back to the same configuration): what a bundle records to reproduce its fit. "resources" is
/// left out: it does not change the fit.
std::string FitConfigToJson(const FitConfig& config);

}  // namespace groomlight::pipeline
