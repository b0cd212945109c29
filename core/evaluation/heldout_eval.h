// Scores a fitted bundle on a capture's frames (by default the held-out ones: novel views and
// novel lights) in PSNR, SSIM and FLIP on display images, each frame next to its noise floors,
// so that no number is read against noise:
//  * the prediction's floor: the metric between two renders of the bundle with independent
//    seeds (the score itself is of their mean against the capture's image);
//  * the truth's floor: the metric between the two independent renders of the truth that the
//    synthetic capture's truth/pair_a and truth/pair_b hold, when it has them.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/capture/manifest.h"
#include "core/metrics/metrics.h"

namespace groomlight::parallel {
class Communicator;
}

namespace groomlight::evaluation {

enum class Split { kTest, kTrain, kAll };
StatusOr<Split> ParseSplit(const std::string& name);  ///< test, train or all

struct EvalOptions {
    Split split = Split::kTest;
    bool include_back_lit = false;  ///< the fits skip back-lit frames; so does the score by default
    bool with_residual = true;  ///< false: stage 1 alone
    int spp = 128;
    int bounces = 0;  ///< 0: the bundle's (the depth its fit used)
    int rr_depth = 3;
    uint64_t seed = 7;
    std::function<void(int done, int total)> progress;  ///< per camera rendered
    /// The ranks of a data-parallel fit (null: one process): each scores every N-th camera and
    /// every rank gets every frame's scores (the images sink sees only this rank's frames).
    const parallel::Communicator* comm = nullptr;
};

struct FrameEval;
/// What a scored frame was scored on: the capture's image, the prediction (the mean of the two
/// renders, exposed as the capture is) and the mask. Linear.
struct FrameImages {
    const capture::Image &observed, &prediction, &mask;
};
using FrameImagesSink = std::function<void(const FrameEval&, const FrameImages&)>;

struct FrameEval {
    size_t frame = 0;  ///< index into the capture's frames
    std::string camera, light;
    bool novel_view = false, novel_light = false, back_lit = false;
    metrics::DisplayScores score;  ///< mean of the two renders against the capture's image
    double linear_psnr_db = 0;  ///< the same in linear radiance (peak 1), as the fits score
    metrics::DisplayScores prediction_floor;  ///< render 1 against render 2
    std::optional<metrics::DisplayScores> truth_floor;
};

struct ScoreMeans {
    metrics::DisplayScores score, prediction_floor, truth_floor;
    double linear_psnr_db = 0;
    int frames = 0, truth_frames = 0;
};

struct EvalReport {
    std::vector<FrameEval> frames;
    ScoreMeans all, novel_lights, novel_views_known_lights;
    size_t parameters = 0;
    bool residual = false, residual_only = false;
    int spp = 0, bounces = 0;  ///< of each render
    size_t non_finite = 0;  ///< rendered values that were NaN or Inf (counted as black)
    double seconds = 0;
};

/// Means of PSNR (of the per-frame PSNRs, as the fits report), SSIM and FLIP over `frames`
/// selected by `keep`. Infinite floors (identical renders) are left out of the floor means.
ScoreMeans MeanScores(const std::vector<FrameEval>& frames, const std::function<bool(const FrameEval&)>& keep);

/// The frames EvaluateBundle scores under `options` (split, back-lit), in frame order.
std::vector<size_t> ScoredFrames(const capture::Capture& capture, const EvalOptions& options);

/// `images`, when given, sees every scored frame's images (for the report's contact sheet).
StatusOr<EvalReport> EvaluateBundle(const std::filesystem::path& capture_dir, const std::filesystem::path& bundle_dir,
                                    const EvalOptions& options = {}, const FrameImagesSink& images = {});

/// The report as JSON (non-finite numbers as null).
std::string EvalReportJson(const EvalReport& report);

}  // namespace groomlight::evaluation
