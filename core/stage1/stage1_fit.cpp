#include "core/stage1/stage1_fit.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <set>

#include "core/base/binary_reader.h"
#include "core/base/log.h"
#include "core/base/rng.h"
#include "core/base/strings.h"
#include "core/metrics/metrics.h"
#include "core/parallel/communicator.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/scalp_map.h"
#include "core/geometry/strand_io.h"
#include "core/scene/capture_validation.h"
#include "core/scene/frame_split.h"
#include "core/stage1/stage1_checkpoint.h"

namespace groomlight::stage1 {
using scene::CaptureScene;
using scene::FrameData;
using scene::FrameSplit;

namespace {

constexpr double kAdamB1 = 0.9, kAdamB2 = 0.999;

// The mean PSNR of frames from each rank's sums (squared error, pixels; a pair per frame).
StatusOr<HeldOutScore> MeanPsnrOverRanks(std::vector<double> sums, const parallel::Communicator* comm) {
    if (comm) comm->SumInPlace(sums);
    HeldOutScore score;
    double sum = 0;
    for (size_t k = 0; k + 1 < sums.size(); k += 2) {
        sum += metrics::FromSums({sums[k], sums[k + 1]}).psnr_db;
        ++score.frames;
    }
    if (score.frames == 0) return absl::InvalidArgumentError("no frames to score");
    score.mean_psnr_db = sum / double(score.frames);
    return score;
}

// Squared differences between neighbouring layers along w, on the raw values.
double Smoothness(const Stage1Params& p, size_t offset, const VolumeSize& size, double weight,
                  std::vector<double>* grad) {
    if (weight <= 0 || size.layers < 2) return 0;
    double loss = 0;
    size_t plane = size_t(size.height) * size_t(size.width);
    for (int l = 0; l + 1 < size.layers; ++l)
        for (size_t t = 0; t < plane; ++t)
            for (size_t c = 0; c < 3; ++c) {
                size_t a = offset + 3 * (size_t(l) * plane + t) + c, b = a + 3 * plane;
                double d = p.raw()[b] - p.raw()[a];
                loss += weight * d * d;
                if (grad) {
                    (*grad)[b] += 2 * weight * d;
                    (*grad)[a] -= 2 * weight * d;
                }
            }
    return loss / double(plane * 3);
}

}  // namespace

StatusOr<HeldOutScore> RenderFrames(const capture::Capture& capture, const CaptureScene& cs, const Stage1Params& params,
                                    const std::vector<Vec3f>& point_uvw, const std::vector<bool>& scored, int spp,
                                    int bounces, int rr_depth, uint64_t seed, const FrameData* data,
                                    const parallel::Communicator* comm) {
    render::HairMaterial material = params.ToMaterial(point_uvw);
    render::RenderSettings settings;
    settings.spp = spp;
    settings.max_bounces = bounces;
    settings.rr_depth = rr_depth;
    settings.head_albedo = HeadAlbedoFor(capture, params);
    settings.head_texture = cs.head_texture.get();
    settings.rows = parallel::ShareOf(comm);
    std::vector<double> sums;  // per scored frame: squared error, masked pixels (this rank's rows)
    for (size_t c = 0; c < capture.cameras.size(); ++c) {
        std::vector<size_t> frames;
        std::vector<capture::PointLight> lights;
        for (size_t i = 0; i < capture.frames.size(); ++i) {
            const capture::Frame& f = capture.frames[i];
            if (f.camera != c || !scored[i]) continue;
            frames.push_back(i);
            lights.push_back(params.GainedLight(capture.lights[f.light], f.light));
        }
        if (frames.empty()) continue;
        settings.seed = HashCombine(seed, c);
        GROOMLIGHT_ASSIGN_OR_RETURN(auto images,
                                    render::RenderOlat(*cs.scene, material, capture.cameras[c], lights, settings));
        for (size_t k = 0; k < frames.size(); ++k) {
            const capture::Frame& f = capture.frames[frames[k]];
            capture::Image read_image, read_mask;  // only when the frames are not in `data`
            if (!data) {
                GROOMLIGHT_ASSIGN_OR_RETURN(read_image, capture::ReadFrameImage(capture, frames[k]));
                GROOMLIGHT_ASSIGN_OR_RETURN(read_mask, capture::ReadFrameMask(capture, frames[k]));
            }
            const capture::Image& observed = data ? data->images[frames[k]] : read_image;
            const capture::Image& mask = data ? data->masks[frames[k]] : read_mask;
            for (float& v : images[k].pixels) v *= float(f.exposure);
            GROOMLIGHT_ASSIGN_OR_RETURN(metrics::MaskedSums e,
                                        metrics::SumMaskedError(images[k], observed, mask, settings.rows));
            sums.push_back(e.squared_error);
            sums.push_back(e.pixels);
        }
    }
    return MeanPsnrOverRanks(std::move(sums), comm);
}

StatusOr<HeldOutScore> RenderHeldOut(const capture::Capture& capture, const CaptureScene& cs,
                                     const Stage1Params& params, const std::vector<Vec3f>& point_uvw, int spp,
                                     int bounces, int rr_depth, uint64_t seed) {
    const FrameSplit split(capture);
    std::vector<bool> held(capture.frames.size(), false);
    bool any = false;
    for (size_t i = 0; i < capture.frames.size(); ++i) {
        held[i] = split.IsScoredTest(i);
        any |= held[i];
    }
    if (!any) return absl::InvalidArgumentError("the capture has no held-out frames (splits are empty)");
    return RenderFrames(capture, cs, params, point_uvw, held, spp, bounces, rr_depth, seed);
}

StatusOr<Variant> ParseVariant(const std::string& name) {
    for (Variant v : kVariants)
        if (name == VariantName(v)) return v;
    return absl::InvalidArgumentError(StrCat("variant '", name, "': expected orig, nocorr or full"));
}

namespace {

// What every run of one fit shares: the frames, the scene and the strands' scalp coordinates.
struct FitInputs {
    const FrameData& frame_data;
    const CaptureScene& loaded;
    const std::vector<Vec3f>& point_uvw;
};

// One optimisation of one variant, step by step: parameters and frames, the cache schedule,
// batches, the loss and its gradient, Adam with tail averaging, validation and checkpoints.
// Frames lit by a light marked in `held_back_light` are neither trained on nor validated on
// (the corrective selection scores them afterwards).
class Stage1Run {
public:
    Stage1Run(const capture::Capture& capture, const FitInputs& in, const Stage1Options& o,
              const Stage1Control& control, const std::vector<bool>& held_back_light, const SelectionState& selection)
        : capture_(capture), in_(in), o_(o), control_(control), selection_(selection),
          start_(std::chrono::steady_clock::now()), log_(GetLogger("core.fit")),
          rng_(HashCombine(o.seed, 0x737461676531ULL)) {
        ctx_.scene = in.loaded.scene.get();
        ctx_.head_texture = in.loaded.head_texture.get();
        ctx_.comm = control.comm;
        ctx_.lights = capture.lights;
        ctx_.point_uvw = in.point_uvw;
        ctx_.max_bounces = o.bounces;
        ctx_.rr_depth = o.rr_depth;
        // Parameters of the variant; frozen groups keep their start.
        const VolumeSize one{1, 1, 1};
        sigma_size_ = o.variant == Variant::kOrig ? one : o.sigma_volume;
        rot_size_ = o.variant == Variant::kFull ? o.rotation_volume : one;
        params_ = Stage1Params(sigma_size_, rot_size_, capture.lights.size(), o.max_rotation_degrees);
        params_.Initialise(o.start_beta_m, o.start_beta_n, o.start_alpha, o.start_eta, o.start_sigma_a);
        // The head's albedo: the manifest's, fixed, or fitted from the start where it states none.
        fit_head_ = HeadAlbedoIsFitted(capture);
        params_.SetHeadAlbedo(fit_head_ ? o.start_head_albedo : Vec3d(scene::HeadAlbedo(capture, in.loaded)));
        PrepareStencils(ctx_, params_);
        AssignFrames(held_back_light);
    }

    StatusOr<Stage1Result> Run() {
        if (train_.empty()) return absl::InvalidArgumentError("no training frames (all held out or back-lit)");
        GROOMLIGHT_RETURN_IF_ERROR(Resume());
        if (state_.iteration > 0 && !o_.retrace_every_iteration) {
            Rebuild(state_.refreshes - 1);
            have_cache_ = true;
        }
        for (; state_.iteration < o_.iterations; ++state_.iteration) {
            bool stop = false;
            GROOMLIGHT_RETURN_IF_ERROR(Iterate(state_.iteration, stop));
            if (stop) {
                ++state_.iteration;
                break;
            }
        }
        return Finish();
    }

private:
    // Training frames (not held out, not back-lit) by camera, and the held-out validation frames.
    void AssignFrames(const std::vector<bool>& held_back_light) {
        const FrameSplit split(capture_);
        for (size_t i = 0; i < capture_.frames.size(); ++i) {
            if (held_back_light[capture_.frames[i].light]) continue;
            if (split.IsScoredTest(i)) held_.push_back(i);
            else if (split.IsTrain(i, o_.use_back_lit)) train_.push_back(i);
        }
        std::map<size_t, std::vector<size_t>> by_camera;
        for (size_t i : train_) by_camera[capture_.frames[i].camera].push_back(i);
        train_of_camera_.resize(capture_.cameras.size());
        for (auto& [c, frames] : by_camera) {
            train_cameras_.push_back(c);
            train_of_camera_[c] = frames;
        }
        camera_used_.assign(capture_.cameras.size(), false);
        for (size_t i : train_) camera_used_[capture_.frames[i].camera] = true;
        for (size_t i : held_) camera_used_[capture_.frames[i].camera] = true;
        caches_.resize(capture_.cameras.size());
    }

    Status Resume() {
        state_.raw = params_.raw();
        state_.m.assign(params_.size(), 0.0);
        state_.v.assign(params_.size(), 0.0);
        state_.cache_raw = state_.raw;
        state_.average.assign(params_.size(), 0.0);
        if (!control_.resume || o_.checkpoint.empty() || !std::filesystem::exists(o_.checkpoint)) return Status();
        GROOMLIGHT_ASSIGN_OR_RETURN(state_, ReadCheckpoint(o_.checkpoint, params_.size()));
        rng_.Restore(state_.rng_state, state_.rng_inc);
        params_.raw() = state_.raw;
        if (state_.cache_spp == 0) state_.cache_spp = o_.cache_spp;  // a checkpoint before version 4
        log_->info("stage 1: resuming from {} at iteration {}", o_.checkpoint.string(), state_.iteration);
        result_.resumed_from = state_.iteration;
        return Status();
    }

    // ---- the cache schedule ----

    // (Re)traces the cameras marked in `which` (all used ones by default) under cache_raw.
    void Rebuild(int refresh_index, const std::vector<bool>* which = nullptr,
                 const std::vector<bool>* lights = nullptr) {
        Stage1Params at = params_;
        at.raw() = state_.cache_raw;
        for (size_t c = 0; c < caches_.size(); ++c)
            if (which ? (*which)[c] : camera_used_[c])
                caches_[c] = std::make_unique<CameraCache>(
                    CameraCache::Build(ctx_, at, capture_.cameras[c], c, state_.cache_spp,
                                       HashCombine(o_.seed, 1000 + uint64_t(refresh_index)), lights));
        size_t bytes = 0;
        for (const auto& c : caches_)
            if (c) bytes += c->bytes();
        result_.cache_bytes = std::max(result_.cache_bytes, bytes);
    }

    // Re-trace mode: only the frames' cameras, shadow rays only to the frames' lights.
    void RetraceFor(const std::vector<size_t>& frames, int refresh_index) {
        std::vector<bool> cams(capture_.cameras.size(), false), lights(capture_.lights.size(), false);
        for (size_t i : frames) {
            cams[capture_.frames[i].camera] = true;
            lights[capture_.frames[i].light] = true;
        }
        state_.cache_raw = params_.raw();
        state_.cache_spp = CacheSppAt(state_.iteration);
        Rebuild(refresh_index, &cams, &lights);
    }

    // The caches' samples per pixel at iteration `it`: tail_cache_spp in the averaged tail.
    int CacheSppAt(int it) const {
        const bool tail = o_.tail_cache_spp > 0 && it >= int(o_.average_from * o_.iterations);
        return tail ? o_.tail_cache_spp : o_.cache_spp;
    }

    // A refresh before iteration `it`: the first, every refresh_every, when re-weighting spreads,
    // or when the tail's sample count begins.
    void RefreshCacheIfDue(int it) {
        if (o_.retrace_every_iteration) return;
        if (have_cache_ && !(o_.refresh_every > 0 && it % o_.refresh_every == 0) &&
            !(state_.spread > o_.refresh_spread) && CacheSppAt(it) == state_.cache_spp)
            return;
        state_.cache_spp = CacheSppAt(it);
        state_.cache_raw = params_.raw();
        Rebuild(state_.refreshes++);
        have_cache_ = true;
        ++result_.cache_refreshes;
    }

    // ---- the batch sampler ----

    // `batch_cameras` random training cameras, the images spread over them, distinct frames per
    // camera (partial Fisher-Yates).
    std::vector<size_t> SampleBatch() {
        std::vector<size_t> chosen;
        std::vector<size_t> cams = train_cameras_;
        size_t nc = std::min(cams.size(), size_t(std::max(1, o_.batch_cameras)));
        for (size_t i = 0; i < nc; ++i) std::swap(cams[i], cams[i + rng_.NextBounded(uint32_t(cams.size() - i))]);
        for (size_t i = 0; i < nc; ++i) {
            std::vector<size_t> frames = train_of_camera_[cams[i]];  // a copy: nothing carries over (resume)
            size_t want = std::min(frames.size(), size_t(o_.batch) / nc + (i < size_t(o_.batch) % nc ? 1 : 0));
            for (size_t j = 0; j < want; ++j) {
                std::swap(frames[j], frames[j + rng_.NextBounded(uint32_t(frames.size() - j))]);
                chosen.push_back(frames[j]);
            }
        }
        return chosen;
    }

    // ---- the loss ----

    // The batch's loss and gradient with the smoothness terms; non-finite values stop the run.
    StatusOr<EngineResult> BatchLoss(const std::vector<size_t>& chosen, int it) {
        const FrameData& data = in_.frame_data;
        std::vector<LossImage> batch;
        for (size_t i : chosen) {
            const capture::Frame& f = capture_.frames[i];
            batch.push_back({caches_[f.camera].get(), f.light, &data.images[i], &data.masks[i], f.exposure});
        }
        EngineResult r = EvaluateLoss(ctx_, params_, batch, o_.loss, true);
        r.loss += Smoothness(params_, params_.sigma_offset(), sigma_size_, o_.smooth_sigma, &r.grad);
        if (o_.variant == Variant::kFull)
            r.loss += Smoothness(params_, params_.rotation_offset(), rot_size_, o_.smooth_rotation, &r.grad);
        if (!std::isfinite(r.loss))
            return absl::InternalError(StrCat("stage 1: the loss is not finite at iteration ", it,
                                              " (last checkpoint kept: ", o_.checkpoint.string(), ")"));
        for (size_t i = 0; i < r.grad.size(); ++i)
            if (!std::isfinite(r.grad[i]))
                return absl::InternalError(StrCat("stage 1: non-finite gradient at iteration ", it, " in the ",
                                                  GroupName(params_.GroupOf(i)),
                                                  " group (last checkpoint kept: ", o_.checkpoint.string(), ")"));
        return r;
    }

    // ---- the optimiser ----

    double LearningRate(Group g) const {
        switch (g) {
            case Group::kGlobal: return o_.lr_globals;
            case Group::kSigma: return o_.lr_sigma;
            case Group::kRotation: return o_.lr_rotation;
            case Group::kGain: return o_.lr_gains;
            case Group::kHead: return fit_head_ ? o_.lr_head_albedo : 0.0;
        }
        return 0.0;
    }

    // Adam with an exponential learning-rate decay; the correctives stay frozen outside `full`.
    void AdamStep(const std::vector<double>& grad, int it) {
        double decay = std::pow(o_.final_lr_fraction, double(it) / std::max(1, o_.iterations - 1));
        double c1 = 1 - std::pow(kAdamB1, it + 1), c2 = 1 - std::pow(kAdamB2, it + 1);
        const std::array<double, 3> level = VolumeGradientSums(grad);
        const std::vector<double> shape = WithoutVolumeMean(grad, level);
        for (size_t i = 0; i < params_.size(); ++i) {
            Group g = params_.GroupOf(i);
            if ((g == Group::kRotation && o_.variant != Variant::kFull) || (g == Group::kHead && !fit_head_)) continue;
            params_.raw()[i] -= LearningRate(g) * decay * AdamMove(state_.m[i], state_.v[i], shape[i], c1, c2);
        }
        StepVolumeMean(level, LearningRate(Group::kSigma) * decay, c1, c2);
        // Tail averaging (Polyak-Ruppert): the mean of the iterates over the last part of the run
        // cancels most of the gradient noise that the iterates still carry.
        if (it >= int(o_.average_from * o_.iterations)) {
            ++state_.averaged;
            for (size_t i = 0; i < params_.size(); ++i)
                state_.average[i] += (params_.raw()[i] - state_.average[i]) / state_.averaged;
        }
    }

    // Adam's normalised move for one parameter, its moments updated with `grad`.
    static double AdamMove(double& m, double& v, double grad, double c1, double c2) {
        m = kAdamB1 * m + (1 - kAdamB1) * grad;
        v = kAdamB2 * v + (1 - kAdamB2) * grad * grad;
        return (m / c1) / (std::sqrt(v / c2) + 1e-8);
    }

    // The absorption volume's gradient summed over its texels, per channel (zero without a volume).
    std::array<double, 3> VolumeGradientSums(const std::vector<double>& grad) const {
        std::array<double, 3> sums{};
        const size_t texels = sigma_size_.texels(), at = params_.sigma_offset();
        if (texels < 2) return sums;
        for (size_t t = 0; t < texels; ++t)
            for (size_t c = 0; c < 3; ++c) sums[c] += grad[at + 3 * t + c];
        return sums;
    }

    // `grad` with the volume's mean gradient per channel (`sums` / texels) taken out of its
    // texels: the texels shape the volume and StepVolumeMean moves its level, so that the level
    // does not move twice as fast as any other parameter.
    std::vector<double> WithoutVolumeMean(std::vector<double> grad, const std::array<double, 3>& sums) const {
        const size_t texels = sigma_size_.texels(), at = params_.sigma_offset();
        if (texels < 2) return grad;
        for (size_t t = 0; t < texels; ++t)
            for (size_t c = 0; c < 3; ++c) grad[at + 3 * t + c] -= sums[c] / double(texels);
        return grad;
    }

    // The volume's log-mean per channel moves as one more parameter, beside its texels: each
    // texel sees few pixels, and Adam scales a noisy gradient's steps down to almost nothing, so
    // the texels alone kept the volume's overall absorption near its start (on pbrt_lite, +55 %
    // in red after 200 iterations). The texels' summed gradient (`sums`) is steady enough to move it.
    void StepVolumeMean(const std::array<double, 3>& sums, double lr, double c1, double c2) {
        const size_t texels = sigma_size_.texels(), at = params_.sigma_offset();
        if (texels < 2) return;
        for (size_t c = 0; c < 3; ++c) {
            const double move = lr * AdamMove(state_.mean_m[c], state_.mean_v[c], sums[c], c1, c2);
            for (size_t t = 0; t < texels; ++t) params_.raw()[at + 3 * t + c] -= move;
        }
    }

    // ---- validation and checkpoints ----

    double Validate() {
        if (held_.empty()) return 0.0;
        if (o_.retrace_every_iteration) RetraceFor(held_, state_.refreshes++);
        std::vector<double> sums;  // per frame: squared error, masked pixels (this rank's rows)
        for (size_t i : held_) {
            const capture::Frame& f = capture_.frames[i];
            capture::Image est = EstimateImage(ctx_, params_, *caches_[f.camera], f.light);
            for (float& x : est.pixels) x *= float(f.exposure);
            auto e = metrics::SumMaskedError(est, in_.frame_data.images[i], in_.frame_data.masks[i], ctx_.share());
            if (!e.ok()) continue;  // the same frames fail on every rank (sizes are checked up front)
            sums.push_back(e->squared_error);
            sums.push_back(e->pixels);
        }
        auto score = MeanPsnrOverRanks(std::move(sums), ctx_.comm);
        return score.ok() ? score->mean_psnr_db : 0.0;
    }

    // The state at the start of iteration `iteration`: parameters, moments, RNG.
    Status Checkpoint(int iteration) {
        FitState snap = state_;
        snap.iteration = iteration;
        snap.raw = params_.raw();
        snap.rng_state = rng_.state();
        snap.rng_inc = rng_.increment();
        if (ctx_.comm && !ctx_.comm->is_root()) return Status();  // every rank holds the same state
        GROOMLIGHT_RETURN_IF_ERROR(WriteCheckpoint(o_.checkpoint, selection_, snap));
        if (control_.checkpointed) control_.checkpointed(iteration);
        return Status();
    }
    bool Checkpointing() const { return o_.checkpoint_every > 0 && !o_.checkpoint.empty(); }

    // ---- one iteration ----

    Status Iterate(int it, bool& stop) {
        if (control_.cancel && control_.cancel->load()) {
            // A checkpoint of exactly here, so that a pause or a shutdown loses no iteration.
            if (Checkpointing() && it > 0) GROOMLIGHT_RETURN_IF_ERROR(Checkpoint(it));
            return absl::CancelledError(StrCat("stage 1 cancelled at iteration ", it));
        }
        RefreshCacheIfDue(it);
        std::vector<size_t> chosen = SampleBatch();
        if (o_.retrace_every_iteration) {
            RetraceFor(chosen, state_.refreshes++);
            ++result_.cache_refreshes;
        }
        GROOMLIGHT_ASSIGN_OR_RETURN(EngineResult r, BatchLoss(chosen, it));
        loss_ = r.loss;
        state_.losses.push_back(loss_);
        state_.spread = r.log_weight_spread;
        log_->debug("stage 1: iteration {} loss {:.6g} beta_m {:.4f} beta_n {:.4f} eta {:.4f} spread {:.3f}", it,
                    r.loss, params_.beta_m(), params_.beta_n(), params_.eta(), state_.spread);
        AdamStep(r.grad, it);
        Stage1Progress prog{"", it + 1, o_.iterations, loss_, 0, 0, 0};
        const bool last = it + 1 == o_.iterations;
        if (o_.validate_every > 0 && ((it + 1) % o_.validate_every == 0 || last)) {
            prog.heldout_psnr_db = result_.heldout_psnr_db = Validate();
            state_.validated_at.push_back(it + 1);
            state_.validation_psnr_db.push_back(prog.heldout_psnr_db);
            if (prog.heldout_psnr_db > state_.best_psnr + 0.01) {
                state_.best_psnr = prog.heldout_psnr_db;
                state_.stale = 0;
            } else ++state_.stale;
        }
        prog.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        prog.eta_s = prog.elapsed_s / (it + 1) * (o_.iterations - it - 1);
        if (control_.progress) control_.progress(prog);
        if (Checkpointing() && (it + 1) % o_.checkpoint_every == 0) GROOMLIGHT_RETURN_IF_ERROR(Checkpoint(it + 1));
        if (o_.patience > 0 && state_.stale >= o_.patience) {
            log_->info("stage 1: held-out PSNR plateaued at iteration {}", it + 1);
            stop = true;
        }
        return Status();
    }

    Stage1Result Finish() {
        if (state_.averaged > 0) params_.raw() = state_.average;
        if (o_.validate_every > 0 && state_.averaged > 0) result_.heldout_psnr_db = Validate();
        result_.params = params_;
        result_.point_uvw = ctx_.point_uvw;
        result_.iterations_run = state_.iteration;
        result_.final_loss = loss_;
        // Divergence shows as a batch loss that ends higher than it began (means of 10, for the noise).
        const std::vector<double>& losses = state_.losses;
        const size_t n = std::min<size_t>(10, losses.size());
        for (size_t i = 0; i < n; ++i) {
            result_.initial_loss_mean += losses[i] / double(n);
            result_.final_loss_mean += losses[losses.size() - n + i] / double(n);
        }
        result_.curves = {state_.losses, state_.validated_at, state_.validation_psnr_db};
        result_.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        return std::move(result_);
    }

    const capture::Capture& capture_;
    const FitInputs& in_;
    const Stage1Options& o_;
    const Stage1Control& control_;
    const SelectionState& selection_;
    const std::chrono::steady_clock::time_point start_;
    std::shared_ptr<spdlog::logger> log_;
    EngineContext ctx_;
    VolumeSize sigma_size_, rot_size_;
    Stage1Params params_;
    std::vector<size_t> train_, held_, train_cameras_;
    std::vector<std::vector<size_t>> train_of_camera_;
    std::vector<bool> camera_used_;
    std::vector<std::unique_ptr<CameraCache>> caches_;
    bool have_cache_ = false;
    bool fit_head_ = false;  // the manifest states no head albedo
    FitState state_;
    Pcg32 rng_;
    double loss_ = 0;
    Stage1Result result_;
};

StatusOr<Stage1Result> RunFit(const capture::Capture& capture, const FitInputs& in, const Stage1Options& o,
                              const Stage1Control& control, const std::vector<bool>& held_back_light,
                              const SelectionState& selection = {}) {
    Stage1Run run(capture, in, o, control, held_back_light, selection);
    return run.Run();
}

}  // namespace

namespace {

// Held-back lights for the corrective selection: every n-th training light (counted from the
// middle of the first n), never the capture's held-out lights, which score the result; and the
// frames they light, which the selection scores. Empty when the fit does not select.
struct HeldBack {
    std::vector<bool> lights, scored;
    int frames = 0;
    bool any() const { return frames > 0; }
};

HeldBack HeldBackForSelection(const capture::Capture& capture, const Stage1Options& o) {
    HeldBack h;
    h.lights.assign(capture.lights.size(), false);
    h.scored.assign(capture.frames.size(), false);
    if (o.variant != Variant::kFull || !o.select_correctives || o.retrace_every_iteration) return h;
    const FrameSplit split(capture);
    const std::set<size_t>& train_lights = split.train_lights();
    for (size_t l : scene::EveryNth(train_lights, o.selection_light_every)) h.lights[l] = true;
    for (size_t i = 0; i < capture.frames.size(); ++i) {
        // Held-back lights are training lights, so these frames are training frames.
        h.scored[i] = split.IsTrain(i) && h.lights[capture.frames[i].light];
        h.frames += h.scored[i];
    }
    if (train_lights.size() < 3 || h.frames == 0)
        return HeldBack{std::vector<bool>(capture.lights.size(), false), {}, 0};
    return h;
}

// A phase's control: progress and checkpoints counted over the phases a selection runs, from
// `first` (1 when the homogeneous candidate is not tried) to the final fit, `last`.
Stage1Control PhaseControl(const Stage1Control& control, int first, int phase, int last, std::string what, bool resume,
                           int iterations, double before) {
    Stage1Control c = control;
    c.resume = resume;
    const int count = last + 1 - first, index = phase - first;
    const int offset = index * iterations, total = count * iterations;
    if (control.progress)
        c.progress = [&control, offset, total, before, index, count, last, phase, what](const Stage1Progress& p) {
            Stage1Progress q = p;
            q.phase =
                StrCat(phase < last ? "model selection: " : "", "fit ", index + 1, " of ", count, " (", what, ")");
            q.iteration = p.iteration + offset;
            q.total = total;
            q.elapsed_s = before + p.elapsed_s;
            q.eta_s = q.iteration > 0 ? q.elapsed_s / q.iteration * (total - q.iteration) : 0;
            control.progress(q);
        };
    if (control.checkpointed)
        c.checkpointed = [&control, offset](int iteration) { control.checkpointed(iteration + offset); };
    return c;
}

// The smallest model that no larger one beats by the tolerance, walking up from `first`: a step
// up is kept only when it gains the tolerance over the model kept so far.
size_t Ladder(const std::vector<double>& scores, size_t first, double tolerance_db) {
    size_t chosen = first;
    for (size_t k = first + 1; k < scores.size(); ++k)
        if (scores[k] >= scores[chosen] + tolerance_db) chosen = k;
    return chosen;
}

// The ladder's scores below the correctives: homogeneous, then the volumes coarsest first.
std::vector<double> ScoresBelowCorrectives(const CorrectiveChoice& c) {
    std::vector<double> scores{c.orig_db};
    scores.insert(scores.end(), c.volume_db.begin(), c.volume_db.end());
    return scores;
}

// The resolution the correctives' candidate uses: the volume kept so far, or, where the
// homogeneous model leads, the ladder of the volumes alone.
int CorrectiveLevel(const CorrectiveChoice& c, int first, double tolerance_db) {
    const size_t kept = Ladder(ScoresBelowCorrectives(c), size_t(first), tolerance_db);
    return kept >= 1 ? int(kept) - 1 : int(Ladder(c.volume_db, 0, tolerance_db));
}

// The score of the model kept before the correctives' step: what they had to beat.
double ScoreBeforeCorrectives(const CorrectiveChoice& c, int first, double tolerance_db) {
    const std::vector<double> scores = ScoresBelowCorrectives(c);
    return scores[Ladder(scores, size_t(first), tolerance_db)];
}

// The decision over the whole ladder (homogeneous, the volumes coarsest first, the correctives).
void ChooseModel(CorrectiveChoice& c, int first, double tolerance_db) {
    const int corrective_level = CorrectiveLevel(c, first, tolerance_db);
    std::vector<double> scores = ScoresBelowCorrectives(c);
    scores.push_back(c.full_db);
    const size_t chosen = Ladder(scores, size_t(first), tolerance_db);
    c.kept = chosen == scores.size() - 1;
    c.volume_kept = chosen >= 1;
    c.level = c.kept || !c.volume_kept ? corrective_level : int(chosen) - 1;
    c.nocorr_db = c.volume_db[size_t(c.level)];
}

// The model a fit's options describe, as progress and the log name it.
std::string ModelName(const Stage1Options& o) {
    switch (o.variant) {
        case Variant::kOrig: return "homogeneous absorption";
        case Variant::kNoCorr: return StrCat("absorption volume ", VolumeSizeName(o.sigma_volume));
        case Variant::kFull: return StrCat("volume ", VolumeSizeName(o.sigma_volume), " and correctives");
    }
    return "?";
}

// The options of the selection's candidate `phase` (0 homogeneous, 1 to `levels` the volumes,
// then the correctives), its volume `size`; scored only at the end, so no validation.
Stage1Options CandidateOptions(const Stage1Options& o, int phase, int levels, const VolumeSize& size) {
    Stage1Options so = o;
    so.validate_every = 0;
    so.patience = 0;
    so.variant = phase == 0 ? Variant::kOrig : phase <= levels ? Variant::kNoCorr : Variant::kFull;
    so.sigma_volume = size;
    return so;
}

void LogChoice(const CorrectiveChoice& c, const std::string& chosen) {
    auto db = [](double x) { return x == kNotFitted ? std::string("not fitted") : fmt::format("{:.3f} dB", x); };
    std::string volumes;
    for (size_t k = 0; k < c.volume_sizes.size(); ++k)
        volumes += StrCat(", ", db(c.volume_db[k]), " volume ", VolumeSizeName(c.volume_sizes[k]));
    GetLogger("core.fit")
        ->info("stage 1: {} (held-back frames: {} homogeneous{}, {} with correctives, {} frames)", chosen,
               db(c.orig_db), volumes, db(c.full_db), c.frames);
}

// A checkpoint's selection on this fit's resolutions: one written with fewer (an older version's
// one) holds the finest of them, and the coarser ones count as not fitted.
Status AlignSelection(SelectionState& sel, size_t levels, const std::filesystem::path& checkpoint) {
    const size_t stored = sel.choice.volume_db.size();
    if (sel.phase == SelectionState::kNoSelection || stored > levels)
        return absl::FailedPreconditionError(StrCat(checkpoint.string(), ": the checkpoint is of a fit with ",
                                                    sel.phase == SelectionState::kNoSelection ? 0 : stored,
                                                    " volume resolutions in its model selection, this fit has ", levels,
                                                    "; start it afresh"));
    const int shift = int(levels - stored);
    sel.choice.volume_db.insert(sel.choice.volume_db.begin(), size_t(shift), kNotFitted);
    if (sel.phase >= 1) sel.phase += shift;
    sel.choice.level += shift;
    return Status();
}

// Mean radiance in the masks of `frames` (one camera) rendered at `bounces`.
StatusOr<double> MaskedRadiance(const capture::Capture& capture, const FitInputs& in, const Stage1Params& params,
                                const std::vector<size_t>& frames, int bounces, int rr_depth, int spp, uint64_t seed,
                                PixelShare rows) {
    render::RenderSettings settings;
    settings.spp = spp;
    settings.max_bounces = bounces;
    settings.rr_depth = rr_depth;  // roulette draws after a vertex: shallow renders stay prefixes
    settings.seed = seed;
    settings.head_albedo = HeadAlbedoFor(capture, params);
    settings.head_texture = in.loaded.head_texture.get();
    settings.rows = rows;
    std::vector<capture::PointLight> lights;
    for (size_t i : frames) {
        const size_t light = capture.frames[i].light;
        lights.push_back(params.GainedLight(capture.lights[light], light));
    }
    const size_t camera = capture.frames[frames[0]].camera;
    GROOMLIGHT_ASSIGN_OR_RETURN(auto images,
                                render::RenderOlat(*in.loaded.scene, params.ToMaterial(in.point_uvw),
                                                   capture.cameras[camera], lights, settings));
    double sum = 0;
    for (size_t k = 0; k < frames.size(); ++k) {
        const capture::Image& mask = in.frame_data.masks[frames[k]];
        for (int y = 0; y < mask.height; ++y)
            for (int x = 0; x < mask.width; ++x)
                if (rows.OwnsRow(y) && mask.at(x, y, 0) > 0.5f)
                    for (int c = 0; c < 3; ++c) sum += images[k].at(x, y, c);
    }
    return sum;
}

// The fewest candidate bounces whose truncation loses at most the tolerance of the light, at the
// material of a short fit with the fewest (Stage1Options::select_bounces).
StatusOr<BounceChoice> ChooseBounces(const capture::Capture& capture, const FitInputs& in, const Stage1Options& o,
                                     const Stage1Control& control) {
    BounceChoice choice;
    choice.tried = true;
    choice.candidates = o.bounce_candidates;
    std::sort(choice.candidates.begin(), choice.candidates.end());
    choice.reference = choice.candidates.back() + 4;
    Stage1Options so = o;
    so.variant = Variant::kOrig;
    so.bounces = choice.candidates.front();
    so.iterations = std::max(10, o.iterations / 8);  // a rough material is enough to weigh the bounces
    so.validate_every = so.patience = so.checkpoint_every = 0;
    so.checkpoint.clear();
    Stage1Control quiet;
    quiet.cancel = control.cancel;
    quiet.comm = control.comm;
    GetLogger("core.fit")->info("stage 1: choosing the bounces ({} iterations at {})", so.iterations, so.bounces);
    GROOMLIGHT_ASSIGN_OR_RETURN(Stage1Result probe,
                                RunFit(capture, in, so, quiet, std::vector<bool>(capture.lights.size(), false)));
    const FrameSplit split(capture);
    const std::set<size_t> lights = scene::EveryNth(split.train_lights(), o.selection_light_every);
    const PixelShare rows = parallel::ShareOf(control.comm);
    std::vector<double> total(choice.candidates.size() + 1, 0.0);
    for (size_t cam = 0; cam < capture.cameras.size(); ++cam) {
        std::vector<size_t> frames;
        for (size_t i = 0; i < capture.frames.size(); ++i) {
            const capture::Frame& f = capture.frames[i];
            if (f.camera == cam && split.IsTrain(i) && !f.back_lit && lights.count(f.light)) frames.push_back(i);
        }
        if (frames.empty()) continue;
        const uint64_t seed = HashCombine(o.seed, HashCombine(0x626f756e, cam));
        for (size_t k = 0; k <= choice.candidates.size(); ++k) {
            const int b = k < choice.candidates.size() ? choice.candidates[k] : choice.reference;
            GROOMLIGHT_ASSIGN_OR_RETURN(
                double sum, MaskedRadiance(capture, in, probe.params, frames, b, o.rr_depth, o.bounce_spp, seed, rows));
            total[k] += sum;
        }
    }
    if (control.comm) control.comm->SumInPlace(total);
    const double ref = total.back();
    choice.chosen = choice.candidates.back();
    for (size_t k = 0; k < choice.candidates.size(); ++k) {
        choice.missing.push_back(ref > 0 ? (ref - total[k]) / ref : 0.0);
        if (choice.missing.back() <= o.bounce_tolerance && choice.chosen == choice.candidates.back())
            choice.chosen = std::min(choice.chosen, choice.candidates[k]);
    }
    GetLogger("core.fit")
        ->info("stage 1: {} bounces (light beyond them: {:.4f}; {} bounces the reference)", choice.chosen,
               choice.missing[0], choice.reference);
    return choice;
}

// The fit at the chosen bounces: the corrective selection (when asked) and the final fit.
StatusOr<Stage1Result> FitWithBounces(const capture::Capture& capture, const FitInputs& in, const Stage1Options& o,
                                      const Stage1Control& control);

}  // namespace

std::string VolumeSizeName(const VolumeSize& v) { return StrCat(v.layers, "x", v.height, "x", v.width); }

std::vector<VolumeSize> VolumeLevels(const VolumeSize& finest, int levels) {
    std::vector<VolumeSize> sizes{finest};
    auto half = [](int n) { return std::max(1, n / 2); };
    while (int(sizes.size()) < levels) {
        const VolumeSize& f = sizes.front();
        const VolumeSize coarser{half(f.layers), half(f.height), half(f.width)};
        if (coarser.texels() <= 1) break;  // one texel is the homogeneous candidate
        sizes.insert(sizes.begin(), coarser);
    }
    return sizes;
}

StatusOr<Stage1Result> FitStage1(const capture::Capture& capture, const Stage1Options& options,
                                 const Stage1Control& control) {
    auto start = std::chrono::steady_clock::now();
    // Read everything once and check it before any long work.
    GROOMLIGHT_ASSIGN_OR_RETURN(FrameData frame_data, scene::ReadFrames(capture));
    GROOMLIGHT_ASSIGN_OR_RETURN(CaptureScene loaded, scene::LoadCaptureScene(capture));
    GROOMLIGHT_RETURN_IF_ERROR(scene::CheckFitInputs(capture, loaded.strands, frame_data));
    GROOMLIGHT_ASSIGN_OR_RETURN(geometry::ScalpMap map,
                                geometry::ScalpMap::Build(loaded.strands, loaded.head_or_null()));
    std::vector<Vec3f> point_uvw = map.MapPoints(loaded.strands);
    FitInputs in{frame_data, loaded, point_uvw};
    Stage1Options o = options;
    BounceChoice bounces;
    if (o.select_bounces && o.bounce_candidates.size() > 1) {
        GROOMLIGHT_ASSIGN_OR_RETURN(bounces, ChooseBounces(capture, in, o, control));
        o.bounces = bounces.chosen;
    }
    GROOMLIGHT_ASSIGN_OR_RETURN(Stage1Result result, FitWithBounces(capture, in, o, control));
    result.bounces = bounces;
    result.bounces_used = o.bounces;
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
}

namespace {

StatusOr<Stage1Result> FitWithBounces(const capture::Capture& capture, const FitInputs& in, const Stage1Options& o,
                                      const Stage1Control& control) {
    auto start = std::chrono::steady_clock::now();
    auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
    const CaptureScene& loaded = in.loaded;
    const FrameData& frame_data = in.frame_data;
    const std::vector<Vec3f>& point_uvw = in.point_uvw;
    const std::vector<bool> none(capture.lights.size(), false);
    const HeldBack held_back = HeldBackForSelection(capture, o);
    if (!held_back.any()) return RunFit(capture, in, o, control, none);

    // Which model pays (DESIGN 4.5): the candidates fitted without the held-back lights and
    // scored on their frames by fresh renders with common random numbers, so that the render
    // noise cancels in the comparison; then the chosen one on every frame. The phases share the
    // checkpoint, which says which phase it holds and what the phases before it scored, so a
    // resumed fit continues in the phase it was stopped in.
    const std::vector<VolumeSize> sizes = VolumeLevels(o.sigma_volume, o.volume_levels);
    const int first = o.select_volume ? 0 : 1, levels = int(sizes.size());
    SelectionState sel;
    sel.phase = first;
    sel.choice.volume_db.assign(sizes.size(), kNotFitted);
    if (control.resume && !o.checkpoint.empty() && std::filesystem::exists(o.checkpoint)) {
        GROOMLIGHT_ASSIGN_OR_RETURN(sel, PeekCheckpointSelection(o.checkpoint));
        GROOMLIGHT_RETURN_IF_ERROR(AlignSelection(sel, sizes.size(), o.checkpoint));
    }
    CorrectiveChoice& choice = sel.choice;
    const int last = sel.final_phase(), resume_phase = control.resume ? sel.phase : -1;
    int resumed_from = 0;
    auto phase_control = [&](int phase, const std::string& what) {
        return PhaseControl(control, first, phase, last, what, phase == resume_phase, o.iterations, elapsed());
    };
    for (int phase = std::max(sel.phase, first); phase < last; ++phase) {
        const int level = phase <= levels ? phase - 1 : CorrectiveLevel(choice, first, o.corrective_tolerance_db);
        const Stage1Options so = CandidateOptions(o, phase, levels, sizes[size_t(std::max(level, 0))]);
        sel.phase = phase;
        GROOMLIGHT_ASSIGN_OR_RETURN(
            Stage1Result r, RunFit(capture, in, so, phase_control(phase, ModelName(so)), held_back.lights, sel));
        if (phase == resume_phase && r.resumed_from > 0) resumed_from = (phase - first) * o.iterations + r.resumed_from;
        GROOMLIGHT_ASSIGN_OR_RETURN(
            HeldOutScore s,
            RenderFrames(capture, loaded, r.params, point_uvw, held_back.scored, o.selection_spp, o.bounces, o.rr_depth,
                         HashCombine(o.seed, 0x73656c), &frame_data, control.comm));
        (phase == 0            ? choice.orig_db
             : phase <= levels ? choice.volume_db[size_t(level)]
                               : choice.full_db) = s.mean_psnr_db;
    }
    if (sel.phase < last) {  // every candidate scored just now: decide
        ChooseModel(choice, first, o.corrective_tolerance_db);
        sel.phase = last;
    }
    choice.without_db = ScoreBeforeCorrectives(choice, first, o.corrective_tolerance_db);
    choice.tried = true;
    choice.volume_tried = first == 0;
    choice.volume_sizes = sizes;
    choice.frames = held_back.frames;
    Stage1Options fo = o;
    fo.variant = choice.kept ? Variant::kFull : choice.volume_kept ? Variant::kNoCorr : Variant::kOrig;
    fo.sigma_volume = sizes[size_t(choice.level)];
    LogChoice(choice, ModelName(fo));
    GROOMLIGHT_ASSIGN_OR_RETURN(
        Stage1Result result,
        RunFit(capture, in, fo, phase_control(last, "the chosen model, on every training frame"), none, sel));
    if (resume_phase == last && result.resumed_from > 0)
        resumed_from = (last - first) * o.iterations + result.resumed_from;
    result.resumed_from = resumed_from;
    result.correctives = choice;
    return result;
}

}  // namespace
}  // namespace groomlight::stage1
