// `groomlight report`: one self-contained HTML page (images inlined, PNGs also written beside it)
// for a fitted bundle on its capture: the held-out quality beside its noise floors (the numbers
// of `groomlight eval`, each tagged with its place in eval's JSON), a labelled contact sheet of
// capture / prediction / error, the fit's loss and held-out curves, the parameters with the model
// chosen and why, timings and peak memory, and the fit's speed/accuracy point.
#pragma once

#include <filesystem>
#include <functional>
#include <vector>

#include "core/base/status.h"
#include "core/evaluation/heldout_eval.h"

namespace groomlight::evaluation {

struct ReportOptions {
    EvalOptions eval;  ///< how the frames are scored (eval's defaults)
    int sheet_frames = 6;  ///< rows of the contact sheet, spread over the scored frames
    double error_gain = 4;  ///< error maps show |capture - prediction| on display values times this
};

struct ReportOutput {
    EvalReport eval;
    std::filesystem::path html;
    std::vector<std::filesystem::path> images;  ///< the PNGs beside the page
};

/// Scores the bundle and writes OUT/report.html and OUT/images/*.png (OUT created).
StatusOr<ReportOutput> WriteFitReport(const std::filesystem::path& capture_dir, const std::filesystem::path& bundle_dir,
                                      const std::filesystem::path& out_dir, const ReportOptions& options = {});

}  // namespace groomlight::evaluation
