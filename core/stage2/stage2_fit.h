// Stage 2 end to end: the stage-1 renders of every training frame (once, cached), the residual
// targets (captured minus stage 1), Gaussians and compositing weights per strand fraction, a
// regularised CGLS solve per candidate model stopped on held-back training lights, and model
// selection by coordinate descent: the smallest model whose held-back PSNR is within a
// tolerance of the best. Scored at the end on the capture's held-out frames (novel views and
// novel lights), which no choice above has seen.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/capture/manifest.h"
#include "core/stage1/stage1_params.h"
#include "core/stage2/residual_model.h"
#include "core/stage2/solvers.h"

namespace groomlight::parallel {
class Communicator;
}

namespace groomlight::stage2 {

enum class Solver { kCgls, kAdam };

struct Stage2Options {
    ResidualConfig model;  ///< the model when `select` is false; segments and seed always
    bool select = true;
    std::vector<int> view_degrees{0, 1, 2, 3}, light_degrees{0, 1, 2, 3}, anchor_counts{1, 2, 4, 8};
    std::vector<double> strand_fractions{0.25, 0.5, 1.0};
    double tolerance_db = 0.1;  ///< selection: smallest model within this of the best
    /// A chosen model that gains less than this over no residual on the held-back frames is
    /// dropped: the bundle then renders stage 1 alone.
    double min_gain_db = 0.05;
    /// Sobolev ridge, relative to the mean of diag(A^T A): the model's when `select` is false,
    /// the descent's when it is true. The solve has far more coefficients than the noisy targets
    /// determine: with 1e-4 every candidate on `small` stopped at CGLS's first iterate; 1 to 10
    /// let it converge on what generalises.
    double ridge = 3;
    /// Selection: the model the degree and k descent reaches is solved at each of these too; the
    /// strongest within the tolerance of the best on the held-back frames is the ridge of the
    /// strand-fraction steps and of the pick.
    std::vector<double> ridges{0.3, 3, 30};
    Solver solver = Solver::kCgls;
    /// CGLS's preconditioner: the diagonal blocks of A^T A (one per strand, anchor and channel),
    /// when they take at most this many doubles; the diagonal alone otherwise.
    size_t block_preconditioner_limit = size_t(64) << 20;
    /// CGLS's held-back loss, once past its best, did not come back in any candidate on `small`
    /// or `demo` (the best iterate is the first or second): 3 stale iterations end a solve.
    int max_iterations = 60, patience = 3;
    int validation_light_every = 5;  ///< every n-th training light is held back for stopping/selection
    /// Every n-th training camera is held back too (0: none): view dependence fitted on the
    /// solved views must carry to a view it was not solved on, as it must for novel views.
    int validation_camera_every = 4;
    /// Stage-1 renders of the training frames: the captured ones have 32 spp and sensor noise.
    /// On `demo` 64 spp cost 47 s more and gained 0.013 dB held-out.
    int target_spp = 32;
    int eval_spp = 128;  ///< stage-1 renders of the held-out frames
    int bounces = 4, rr_depth = 3;
    /// Irradiance at a Gaussian includes its visibility of the light (shadow rays).
    bool shadowed = true;
    /// GaussianHair-like baseline: the same Gaussians fitted to the whole image (no BSDF).
    bool whole_image = false;
    std::filesystem::path checkpoint;  ///< candidates done so far ("" = none)
    uint64_t seed = 11;
};

struct Stage2Progress {
    std::string phase;  ///< "targets", "select", "solve", "evaluate"
    int step = 0, total = 0;
    double loss = 0, heldout_psnr_db = 0, elapsed_s = 0, eta_s = 0;
};

struct Stage2Control {
    std::function<void(const Stage2Progress&)> progress;
    const std::atomic<bool>* cancel = nullptr;
    bool resume = false;  ///< skip the candidates recorded in options.checkpoint
    /// The ranks of a data-parallel fit (null: one process): each holds the operator's rows of
    /// its pixel rows (PixelShare) and the solver sums A^T r and the row-space inner products
    /// over them; every rank selects the same model. Only the root writes the checkpoint.
    const parallel::Communicator* comm = nullptr;
};

struct Candidate {
    ResidualConfig config;
    double ridge = 0;
    size_t coefficients = 0;
    double validation_psnr_db = 0;
    double validation_gain_db = 0;  ///< over no residual (the solve's start, x = 0), same frames
    int iterations = 0, best_iteration = 0;
    double seconds = 0;
};

struct HeldOutFrame {
    size_t frame = 0;  ///< index into the capture's frames
    bool novel_light = false;  ///< its light is one of the capture's test lights
    double psnr_stage1_db = 0, psnr_db = 0;
};

struct Stage2Result {
    ResidualModel model;
    std::vector<Candidate> candidates;  ///< in evaluation order
    size_t chosen = 0;  ///< index into candidates
    bool dropped = false;  ///< the chosen model gained under min_gain_db: coefficients zero
    double ridge = 0;  ///< the chosen model's ridge
    size_t paper_coefficients = 0;
    double heldout_psnr_stage1_db = 0;  ///< held-out frames, stage 1 alone
    double heldout_psnr_db = 0;  ///< held-out frames, stage 1 + residual (or the baseline alone)
    size_t heldout_frames = 0;
    std::vector<HeldOutFrame> heldout;  ///< per held-out frame
    int passes = 0;  ///< A + A^T over the training frames, all solves
    std::vector<SolveStep> final_history;  ///< the chosen model's solve, per iteration
    double seconds = 0, target_seconds = 0;
    bool whole_image = false;  ///< fitted as the GaussianHair-like baseline (Stage2Options::whole_image)
};

/// Mean held-out PSNR (stage 1 alone and with the residual) over the frames whose light is one
/// of the capture's test lights (`novel_light`), or over the others: novel views, known lights.
struct HeldOutMeans {
    double psnr_stage1_db = 0, psnr_db = 0;
    int frames = 0;
};
HeldOutMeans MeanHeldOut(const Stage2Result& result, bool novel_light);

/// `stage1` comes from the stage-1 bundle (for whole_image it is ignored).
StatusOr<Stage2Result> FitStage2(const capture::Capture& capture, const stage1::Stage1Params& stage1,
                                 const Stage2Options& options, const Stage2Control& control = {});

/// The bundle's "residual" section for a result (a JSON object): the model's configuration and
/// sizes, the selection record and the metrics, or why the residual was dropped.
std::string ResidualSectionJson(const Stage2Result& result);

}  // namespace groomlight::stage2
