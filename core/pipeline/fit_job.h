// The two fitting stages as jobs: fit, then write the asset bundle. `groomlight fit --local` and
// the daemon's workers both run these, so a local fit and a served one write the same bundle.
#pragma once

#include <filesystem>
#include <string>

#include "core/base/status.h"
#include "core/capture/manifest.h"
#include "core/pipeline/fit_config.h"

namespace groomlight::pipeline {

/// Stage 1 on `capture`, bundle written to `out` (created). `generator` goes to provenance.
StatusOr<stage1::Stage1Result> RunStage1Job(const capture::Capture& capture, const FitConfig& config,
                                            const std::filesystem::path& out, const std::string& generator,
                                            const stage1::Stage1Control& control);

/// Stage 2 on the stage-1 bundle already in `out`, which gains its "residual" section (and residual.bin unless the residual is dropped).
/// Its checkpoint defaults to OUT/stage2.ckpt.
StatusOr<stage2::Stage2Result> RunStage2Job(const capture::Capture& capture, const FitConfig& config,
                                            const std::filesystem::path& out, const stage2::Stage2Control& control);

}  // namespace groomlight::pipeline
