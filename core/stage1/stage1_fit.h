// The stage-1 optimiser: Adam with per-group learning rates and a decaying schedule over random
// batches of training images (back-lit frames excluded), masked L1 or L2 loss, smoothness along
// w, held-out validation on re-weighted estimates, cache refresh every K iterations or when the
// re-weighting spreads, checkpoints from which a run resumes to the same result.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/capture/manifest.h"
#include "core/stage1/path_cache.h"
#include "core/stage1/stage1_params.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/strands.h"
#include "core/render/hair_scene.h"
#include "core/scene/capture_scene.h"

namespace groomlight::stage1 {

enum class Variant { kOrig, kNoCorr, kFull };
inline constexpr Variant kVariants[] = {Variant::kOrig, Variant::kNoCorr, Variant::kFull};
/// "orig", "nocorr" or "full": the name FIT.json, the CLI and the bundle use. Inline, so that
/// reading FIT.json needs no fit code (the fit_config fuzz target links only base).
constexpr const char* VariantName(Variant variant) {
    switch (variant) {
        case Variant::kOrig: return "orig";
        case Variant::kNoCorr: return "nocorr";
        case Variant::kFull: return "full";
    }
    return "?";
}
StatusOr<Variant> ParseVariant(const std::string& name);

struct Stage1Options {
    Variant variant = Variant::kFull;
    VolumeSize sigma_volume{4, 8, 8}, rotation_volume{4, 8, 8};
    /// Correctives bound at 5 degrees: strand reconstructions err by a few degrees, and a looser
    /// bound lets the rotations fit unmodelled lobes (the truth's untilted sheen) on the training
    /// views. On `small`, with the correctives always on, full - nocorr was -0.10 dB at 10
    /// degrees and -0.065 at 5 and at 3; the selection below drops them there.
    double max_rotation_degrees = 5;
    /// Whether the correctives pay is measured per scene (DESIGN 4.5): `full` first fits nocorr
    /// and full without every n-th training light, scores both on those lights' frames (fresh
    /// renders at selection_spp), and keeps the correctives only when they gain at least the
    /// tolerance; then it fits the chosen variant on every frame. Costs a fit per candidate
    /// (see select_volume and volume_levels) and the final one.
    bool select_correctives = true;
    /// With the selection, the homogeneous absorption (orig) is a candidate too, below the
    /// volume: a step up (homogeneous, volume, volume and correctives) is kept only when it gains
    /// the tolerance on the held-back frames. A fourth fit; on a homogeneous truth (pbrt_lite) or
    /// light hair whose volume the capture does not resolve, the homogeneous model wins.
    bool select_volume = true;
    /// The volume's resolution is chosen the same way: the candidates are `sigma_volume` and its
    /// halvings (every axis halved, at least 1), this many in all, coarsest first; each is one
    /// more fit. 1: `sigma_volume` only.
    int volume_levels = 2;
    int selection_light_every = 5, selection_spp = 64;
    double corrective_tolerance_db = 0.02;
    int iterations = 200, batch = 8;
    /// The batch's images come from this many random cameras (their lights share the camera's
    /// cached paths, so more lights per camera cost little: OLAT sharing).
    int batch_cameras = 2;
    double lr_globals = 0.03, lr_sigma = 0.05, lr_rotation = 0.05;
    /// Light gains learn slowly: each light's gain is seen through few images, and a fast gain
    /// absorbs the model's light-dependent errors on the training views instead of the light's
    /// calibration error. On `small` (3 % intensity errors) lr 0.01 gave 36.34 dB held-out for
    /// stage 1, 0.002 gave 36.71 and frozen gains 36.92; with stage 2 on top, 0.002 is best
    /// (37.02 against 36.75 and 36.92), so stage 2 takes over what the gains no longer overfit.
    double lr_gains = 0.002;
    /// The head's albedo learns with the globals' rate (only when the manifest states none).
    double lr_head_albedo = 0.03;
    double final_lr_fraction = 0.1;  ///< exponential decay to this fraction at the last iteration
    double average_from = 0.5;  ///< the result averages the iterates from this fraction of the run on
    /// L2: the mean minimises it, and Monte Carlo and photon noise are unbiased in the mean but
    /// skewed, so L1 (the median) biases the fit. On pbrt_lite (64-spp pbrt frames) L1 ended at
    /// sigma_a -80 % (+54 % with the volume stuck at its start), L2 within 7 %.
    LossKind loss = LossKind::kL2;
    /// Back-lit frames (the manifest's back_lit) are skipped unless this is set: behind the hair
    /// the light reaches the camera through the fibres' edges and the head's silhouette, which the
    /// strand reconstruction places least well. The stability suite measures what they cost.
    bool use_back_lit = false;
    double smooth_sigma = 0.5, smooth_rotation = 10;  ///< weights of the squared w-differences
    /// Fresh paths often, and enough of them: the noise of one cache pulls the fit along the
    /// valley in which beta_n, eta and sigma_a trade off, and the tail average cancels it only
    /// over many caches. On pbrt_lite (the default fit, three seeds) 4 spp every 50 iterations
    /// ended at sigma_a +23 %; 8 every 10 within 11 % with eta 0.04 to 0.10 low; 16 every 10
    /// within 9 % with eta 0.02 to 0.06 low, at about twice the time of 8. Tests that check
    /// plumbing rather than accuracy ask for 4 every 50 (tests/cheap_fit.h).
    int cache_spp = 16, refresh_every = 10;
    /// From `average_from` on, the caches carry this many samples (0: cache_spp throughout), so
    /// that the tail average sums fits to less noisy caches. Off by default: on pbrt_lite (the
    /// default fit, three seeds) 32 in the tail moved beta_m, beta_n, eta and sigma_a by no more
    /// than the seeds' spread (eta -0.065, -0.027, -0.014 against -0.064, -0.028, -0.019) and
    /// cost 40 % more time.
    int tail_cache_spp = 0;
    double refresh_spread = 0.7;  ///< refresh when RMS log re-weighting passes this
    bool retrace_every_iteration = false;
    int validate_every = 25, patience = 4;  ///< early stop after this many validations without gain
    int checkpoint_every = 0;  ///< 0 = no checkpoints
    std::filesystem::path checkpoint;
    uint64_t seed = 1;
    int bounces = 4, rr_depth = 3;
    /// The bounce count a scene needs is chosen per scene (DESIGN 4.5) from these candidates: a
    /// short fit at the fewest (an eighth of the iterations), then renders of the selection's frames at each candidate and at
    /// the most + 4 with common random numbers (a shallow render is a prefix of the deep one); the fewest whose missing light (the mean radiance
    /// the deeper render adds in the masks) is at most `bounce_tolerance` of the total wins.
    /// Off, or with one candidate, `bounces` is used as given.
    bool select_bounces = true;
    std::vector<int> bounce_candidates{4, 8, 12};
    double bounce_tolerance = 0.005;
    int bounce_spp = 8;  ///< of the bounce renders (their sums over many masked pixels are precise)
    /// A fit job scores its bundle as `eval --no-residual` does at this spp (eval's default 128,
    /// so that the two agree); 0 skips the score.
    int heldout_spp = 128;
    // The start (defaults: a middle brown).
    double start_beta_m = 0.25, start_beta_n = 0.35, start_alpha = 2.0, start_eta = 1.5;
    Vec3d start_sigma_a{0.5, 0.8, 1.5};
    Vec3d start_head_albedo{0.3, 0.3, 0.3};  ///< where the manifest states no albedo
};

/// Stage 1 fits the head's albedo when the capture has a head whose manifest states none (no
/// albedo and no albedo texture).
inline bool HeadAlbedoIsFitted(const capture::Capture& capture) {
    return capture.head && !capture.head->albedo_stated();
}
/// The head's albedo when rendering a fit on `capture`: the manifest's where it states one,
/// else the fitted one.
inline Vec3f HeadAlbedoFor(const capture::Capture& capture, const Stage1Params& params) {
    return capture.head && capture.head->albedo ? Vec3f(*capture.head->albedo) : Vec3f(params.HeadAlbedo());
}

struct Stage1Progress {
    /// What runs, when the job is several fits: "corrective selection: fit 1 of 3 (no correctives)".
    std::string phase;
    int iteration = 0, total = 0;
    double loss = 0, heldout_psnr_db = 0, elapsed_s = 0, eta_s = 0;
};

struct Stage1Control {
    std::function<void(const Stage1Progress&)> progress;
    const std::atomic<bool>* cancel = nullptr;
    bool resume = false;  ///< continue from options.checkpoint when it exists
    /// Called after each checkpoint is written (and renamed into place), with its iteration.
    std::function<void(int iteration)> checkpointed;
    /// The ranks of a data-parallel fit (null: one process). Every rank runs the same fit on its
    /// rows of every frame, with the same parameters after each step; only the root writes the
    /// checkpoint and calls `checkpointed`.
    const parallel::Communicator* comm = nullptr;
};

/// The outcome of the model selection (tried only for `full` with select_correctives): the
/// absorption volume against a homogeneous absorption (when select_volume), and the correctives.
struct CorrectiveChoice {
    bool tried = false, kept = true;  ///< kept: the correctives
    bool volume_tried = false, volume_kept = true;
    /// Mean PSNR on the held-back frames; nocorr_db is the chosen resolution's (volume_db[level]).
    double orig_db = 0, nocorr_db = 0, full_db = 0;
    std::vector<VolumeSize> volume_sizes;  ///< the candidate resolutions, coarsest first
    std::vector<double> volume_db;  ///< their scores (kNotFitted: a phase an older checkpoint skipped)
    int level = 0;  ///< the resolution of the volume kept, or of the correctives' candidate
    double without_db = 0;  ///< the model the correctives' step had to beat (kept before it)
    int frames = 0;
};
/// The score of a candidate that was not fitted (never chosen).
inline constexpr double kNotFitted = -1e300;

/// The selection's candidate resolutions: `finest` and its halvings, `levels` in all (fewer
/// where a halving would leave one texel, the homogeneous candidate), coarsest first.
std::vector<VolumeSize> VolumeLevels(const VolumeSize& finest, int levels);
/// "4x8x8": layers x height x width, as logs, progress and `fit` name a volume.
std::string VolumeSizeName(const VolumeSize& v);

/// The outcome of the bounce selection.
struct BounceChoice {
    bool tried = false;
    int chosen = 4;
    std::vector<int> candidates;
    std::vector<double> missing;  ///< per candidate: light a deeper render adds, over its total
    int reference = 0;  ///< the deeper render's bounces
};

/// A run's curves over its iterations: the batch loss (data term plus smoothness) after each,
/// and the validation PSNR (re-weighted estimates of the held-out frames) where it was taken.
struct FitCurves {
    std::vector<double> batch_loss;  ///< [i]: iteration i + 1
    std::vector<int> validated_at;  ///< iterations done at each validation
    std::vector<double> validation_psnr_db;
};

struct Stage1Result {
    Stage1Params params;
    FitCurves curves;  ///< of the final fit (the chosen variant on every training frame)
    std::vector<Vec3f> point_uvw;
    int iterations_run = 0, cache_refreshes = 0;
    int resumed_from = 0;  ///< the checkpoint's iteration when the run resumed, else 0
    double final_loss = 0, seconds = 0;
    /// FitStage1: the last re-weighted validation estimate; a fit job replaces it with eval's
    /// test-split score (pipeline::RunStage1Job), over `heldout_frames` frames.
    double heldout_psnr_db = 0;
    size_t heldout_frames = 0;
    double initial_loss_mean = 0, final_loss_mean = 0;  ///< batch loss over this run's first and last 10 iterations
    size_t cache_bytes = 0;
    CorrectiveChoice correctives;
    BounceChoice bounces;
    int bounces_used = 4;  ///< the walk's depth of the fit (the chosen count when selected)
};

/// Held-out score by fresh renders (not re-weighted estimates): every held-out, non-back-lit
/// frame rendered with the fitted material and gains at `spp`, PSNR in its mask against the
/// capture's image, averaged over frames.
struct HeldOutScore {
    double mean_psnr_db = 0;
    size_t frames = 0;
};
StatusOr<HeldOutScore> RenderHeldOut(const capture::Capture& capture, const scene::CaptureScene& scene,
                                     const Stage1Params& params, const std::vector<Vec3f>& point_uvw, int spp,
                                     int bounces, int rr_depth, uint64_t seed = 7);

/// RenderHeldOut's score over the frames marked in `scored` (images from `data` when given,
/// else read from the capture); with `comm`, each rank renders its rows and the scores add up.
StatusOr<HeldOutScore> RenderFrames(const capture::Capture& capture, const scene::CaptureScene& scene,
                                    const Stage1Params& params, const std::vector<Vec3f>& point_uvw,
                                    const std::vector<bool>& scored, int spp, int bounces, int rr_depth, uint64_t seed,
                                    const scene::FrameData* data = nullptr,
                                    const parallel::Communicator* comm = nullptr);

StatusOr<Stage1Result> FitStage1(const capture::Capture& capture, const Stage1Options& options,
                                 const Stage1Control& control = {});

}  // namespace groomlight::stage1
