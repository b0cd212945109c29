// What a fit will cost before it runs: peak memory and core-seconds, from the manifest, the
// geometry's extent and the configuration alone (no tracing). The daemon checks the estimate at
// admission against its limits; `groomlight fit --local` prints it before it starts.
//
// The memory terms bound what the fit stores: every camera pixel that the scene's projected
// bounding box covers is assumed to start a path, and every path to reach the full depth.
// Roulette, rays that leave between strands and the head's silhouette only make the real figure
// smaller. The time is those counts at rates measured on this project's 2-core build machine
// (bench_fit_estimate prints estimate against measurement), so it too is an upper estimate.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/capture/manifest.h"
#include "core/pipeline/fit_config.h"

namespace groomlight::pipeline {

/// The geometry a fit sees, measured once from the capture's files.
struct SceneExtent {
    size_t strands = 0, points = 0;
    size_t head_triangles = 0;
    Vec3d lo, hi;  ///< bounding box of hair and head, metres, widened by the fibre radius
    /// Pixels of each camera inside the box's projection (all of them when a corner is behind
    /// the camera or the camera is distorted).
    std::vector<uint64_t> covered_pixels;
    /// Per camera, the pixels inside the screen bounds of stage 2's Gaussians (every strand, 8
    /// per strand): a bound on that camera's compositing entries.
    std::vector<double> splat_footprint;
};

/// Reads the strands and the head mesh of `capture` (already validated).
StatusOr<SceneExtent> MeasureSceneExtent(const capture::Capture& capture);

struct CostTerm {
    std::string what;
    double bytes = 0;
};

struct FitEstimate {
    std::vector<CostTerm> memory;  ///< the terms that are alive at the peak
    double core_seconds = 0;  ///< of the whole job on one core
    double peak_bytes() const;
    /// "at most 1.2 GiB (path caches 1.0 GiB, frames 150 MiB, ...), about 40 core-minutes".
    std::string Describe() const;
};

FitEstimate EstimateStage1(const capture::Capture& capture, const SceneExtent& extent,
                           const stage1::Stage1Options& options);
FitEstimate EstimateStage2(const capture::Capture& capture, const SceneExtent& extent,
                           const stage2::Stage2Options& options);

/// The job of `stage` (1 or 2) under `config`. A stage-2 job renders at the depth its stage-1 job
/// chooses, so it is estimated at the deepest candidate.
FitEstimate EstimateJob(const capture::Capture& capture, const SceneExtent& extent, const FitConfig& config, int stage);

/// "1.5 GiB", "320 MiB", "12 KiB".
std::string FormatBytes(double bytes);
/// "45 s", "12 min", "3.4 h".
std::string FormatSeconds(double seconds);

}  // namespace groomlight::pipeline
