#include "core/stage1/stage1_fit.h"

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
#include "core/geometry/head_mesh.h"
#include "core/geometry/scalp_map.h"
#include "core/geometry/strand_io.h"
#include "core/scene/capture_validation.h"
#include "core/scene/frame_split.h"

namespace groomlight::stage1 {
using scene::CaptureScene;
using scene::FrameData;
using scene::FrameSplit;

namespace {

constexpr char kCheckpointMagic[8] = {'G', 'L', 'S', '1', 'C', 'K', 'P', '2'};

// Where a fit with a corrective selection stands: the phase whose optimiser state the checkpoint
// holds (0: nocorr without the held-back lights, 1: full without them, 2: the final fit) and
// the scores of the phases done. A fit without a selection is all phase 2.
struct SelectionState {
    int phase = 2;
    CorrectiveChoice choice;  ///< the scores so far, and once phase 2 is reached the decision
};

struct FitState {
    int iteration = 0, refreshes = 0, stale = 0;
    double best_psnr = -1e300;
    std::vector<double> raw, m, v, cache_raw, average;  ///< average: of the iterates in the tail
    int averaged = 0;
    uint64_t rng_state = 0, rng_inc = 0;
};

Status WriteCheckpoint(const std::filesystem::path& path, const SelectionState& sel, const FitState& s) {
    std::vector<uint8_t> bytes(kCheckpointMagic, kCheckpointMagic + 8);
    AppendBytes(bytes, int64_t(sel.phase));
    AppendBytes(bytes, sel.choice.nocorr_db);
    AppendBytes(bytes, sel.choice.full_db);
    AppendBytes(bytes, uint8_t(sel.choice.kept));
    AppendBytes(bytes, int64_t(s.iteration));
    AppendBytes(bytes, int64_t(s.refreshes));
    AppendBytes(bytes, int64_t(s.stale));
    AppendBytes(bytes, int64_t(s.averaged));
    AppendBytes(bytes, s.best_psnr);
    AppendBytes(bytes, s.rng_state);
    AppendBytes(bytes, s.rng_inc);
    AppendBytes(bytes, uint64_t(s.raw.size()));
    for (const auto* vec : {&s.raw, &s.m, &s.v, &s.cache_raw, &s.average})
        for (double x : *vec) AppendBytes(bytes, x);
    return WriteFileBytesAtomically(path, bytes.data(), bytes.size());
}

// The selection part alone, to know which phase to resume.
StatusOr<SelectionState> ReadCheckpointSelection(BinaryReader& r, const std::filesystem::path& path) {
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectMagic(std::string_view(kCheckpointMagic, 8), "a stage-1 checkpoint (version 2)"));
    SelectionState sel;
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t phase, r.Read<int64_t>("selection phase"));
    if (phase < 0 || phase > 2) return absl::InvalidArgumentError(StrCat(path.string(), ": selection phase ", phase, " is not 0, 1 or 2"));
    sel.phase = int(phase);
    GROOMLIGHT_ASSIGN_OR_RETURN(sel.choice.nocorr_db, r.Read<double>("nocorr score"));
    GROOMLIGHT_ASSIGN_OR_RETURN(sel.choice.full_db, r.Read<double>("full score"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint8_t kept, r.Read<uint8_t>("correctives kept"));
    sel.choice.kept = kept != 0;
    return sel;
}

StatusOr<SelectionState> PeekCheckpointSelection(const std::filesystem::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    BinaryReader r(bytes, path.string());
    return ReadCheckpointSelection(r, path);
}

StatusOr<FitState> ReadCheckpoint(const std::filesystem::path& path, size_t expected) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    BinaryReader r(bytes, path.string());
    GROOMLIGHT_RETURN_IF_ERROR(ReadCheckpointSelection(r, path).status());
    FitState s;
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t it, r.Read<int64_t>("iteration"));
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t refreshes, r.Read<int64_t>("refreshes"));
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t stale, r.Read<int64_t>("stale"));
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t averaged, r.Read<int64_t>("averaged"));
    GROOMLIGHT_ASSIGN_OR_RETURN(s.best_psnr, r.Read<double>("best psnr"));
    GROOMLIGHT_ASSIGN_OR_RETURN(s.rng_state, r.Read<uint64_t>("rng state"));
    GROOMLIGHT_ASSIGN_OR_RETURN(s.rng_inc, r.Read<uint64_t>("rng increment"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t n, r.Read<uint64_t>("parameter count"));
    if (n != expected)
        return absl::InvalidArgumentError(StrCat(path.string(), ": ", n, " parameters, this fit has ", expected));
    s.iteration = int(it);
    s.refreshes = int(refreshes);
    s.stale = int(stale);
    s.averaged = int(averaged);
    for (auto* vec : {&s.raw, &s.m, &s.v, &s.cache_raw, &s.average}) GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(n, "parameters", *vec));
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
    return s;
}

// Squared differences between neighbouring layers along w, on the raw values.
double Smoothness(const Stage1Params& p, size_t offset, const VolumeSize& size, double weight, std::vector<double>* grad) {
    if (weight <= 0 || size.layers < 2) return 0;
    double loss = 0;
    size_t plane = size_t(size.height) * size_t(size.width);
    for (int l = 0; l + 1 < size.layers; ++l)
        for (size_t t = 0; t < plane; ++t)
            for (size_t c = 0; c < 3; ++c) {
                size_t a = offset + 3 * (size_t(l) * plane + t) + c, b = a + 3 * plane;
                double d = p.raw()[b] - p.raw()[a];
                loss += weight * d * d;
                if (grad) { (*grad)[b] += 2 * weight * d; (*grad)[a] -= 2 * weight * d; }
            }
    return loss / double(plane * 3);
}

}  // namespace

StatusOr<HeldOutScore> RenderFrames(const capture::Capture& capture, const CaptureScene& cs, const Stage1Params& params,
                                    const std::vector<Vec3f>& point_uvw, const std::vector<bool>& scored, int spp,
                                    int bounces, int rr_depth, uint64_t seed, const FrameData* data) {
    render::HairMaterial material = params.ToMaterial(point_uvw);
    render::RenderSettings settings;
    settings.spp = spp;
    settings.max_bounces = bounces;
    settings.rr_depth = rr_depth;
    HeldOutScore score;
    double sum = 0;
    for (size_t c = 0; c < capture.cameras.size(); ++c) {
        std::vector<size_t> frames;
        std::vector<capture::PointLight> lights;
        for (size_t i = 0; i < capture.frames.size(); ++i) {
            const capture::Frame& f = capture.frames[i];
            if (f.camera != c || !scored[i]) continue;
            frames.push_back(i);
            capture::PointLight l = capture.lights[f.light];
            for (int k = 0; k < 3; ++k) l.intensity[size_t(k)] *= params.Gain(f.light, k);
            lights.push_back(l);
        }
        if (frames.empty()) continue;
        settings.seed = HashCombine(seed, c);
        GROOMLIGHT_ASSIGN_OR_RETURN(auto images, render::RenderOlat(*cs.scene, material, capture.cameras[c], lights, settings));
        for (size_t k = 0; k < frames.size(); ++k) {
            const capture::Frame& f = capture.frames[frames[k]];
            capture::Image read_image, read_mask;  // only when the frames are not in `data`
            if (!data) {
                GROOMLIGHT_ASSIGN_OR_RETURN(read_image, capture::ReadImage(capture.Resolve(f.image)));
                GROOMLIGHT_ASSIGN_OR_RETURN(read_mask, capture::ReadMask(capture.Resolve(f.mask)));
            }
            const capture::Image& observed = data ? data->images[frames[k]] : read_image;
            const capture::Image& mask = data ? data->masks[frames[k]] : read_mask;
            for (float& v : images[k].pixels) v *= float(f.exposure);
            GROOMLIGHT_ASSIGN_OR_RETURN(metrics::MaskedError e, metrics::CompareMasked(images[k], observed, mask));
            sum += e.psnr_db;
            ++score.frames;
        }
    }
    if (score.frames == 0) return absl::InvalidArgumentError("no frames to score");
    score.mean_psnr_db = sum / double(score.frames);
    return score;
}

StatusOr<HeldOutScore> RenderHeldOut(const capture::Capture& capture, const CaptureScene& cs, const Stage1Params& params,
                                     const std::vector<Vec3f>& point_uvw, int spp, int bounces, int rr_depth,
                                     uint64_t seed) {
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
    if (name == "orig") return Variant::kOrig;
    if (name == "nocorr") return Variant::kNoCorr;
    if (name == "full") return Variant::kFull;
    return absl::InvalidArgumentError(StrCat("variant '", name, "': expected orig, nocorr or full"));
}


namespace {

// What every run of one fit shares: the frames, the scene and the strands' scalp coordinates.
struct FitInputs {
    const FrameData& frame_data;
    const CaptureScene& loaded;
    const std::vector<Vec3f>& point_uvw;
};

// One optimisation of one variant. Frames lit by a light marked in `held_back_light` are neither
// trained on nor validated on (the corrective selection scores them afterwards).
StatusOr<Stage1Result> RunFit(const capture::Capture& capture, const FitInputs& in, const Stage1Options& o,
                              const Stage1Control& control, const std::vector<bool>& held_back_light,
                              const SelectionState& selection = {}) {
    auto start = std::chrono::steady_clock::now();
    auto log = GetLogger("core.fit");
    const std::vector<capture::Image>& images = in.frame_data.images;
    const std::vector<capture::Image>& masks = in.frame_data.masks;
    const auto& scene = in.loaded.scene;
    EngineContext ctx;
    ctx.scene = scene.get();
    ctx.lights = capture.lights;
    ctx.point_uvw = in.point_uvw;
    ctx.max_bounces = o.bounces;
    ctx.rr_depth = o.rr_depth;

    // Parameters of the variant; frozen groups keep their start.
    VolumeSize one{1, 1, 1};
    VolumeSize sigma_size = o.variant == Variant::kOrig ? one : o.sigma_volume;
    VolumeSize rot_size = o.variant == Variant::kFull ? o.rotation_volume : one;
    Stage1Params params(sigma_size, rot_size, capture.lights.size(), o.max_rotation_degrees);
    params.Initialise(o.start_beta_m, o.start_beta_n, o.start_alpha, o.start_eta, o.start_sigma_a);
    PrepareStencils(ctx, params);
    auto frozen = [&](Group g) { return g == Group::kRotation && o.variant != Variant::kFull; };
    auto lr_of = [&](Group g) {
        switch (g) {
            case Group::kGlobal: return o.lr_globals;
            case Group::kSigma: return o.lr_sigma;
            case Group::kRotation: return o.lr_rotation;
            case Group::kGain: return o.lr_gains;
        }
        return 0.0;
    };

    // Frames: training (not held out, not back-lit) and held-out validation.
    const FrameSplit split(capture);
    std::vector<size_t> train, held;
    for (size_t i = 0; i < capture.frames.size(); ++i) {
        if (held_back_light[capture.frames[i].light]) continue;
        if (split.IsScoredTest(i)) held.push_back(i);
        else if (split.IsTrain(i, o.use_back_lit)) train.push_back(i);
    }
    if (train.empty()) return absl::InvalidArgumentError("no training frames (all held out or back-lit)");
    std::map<size_t, std::vector<size_t>> by_camera;
    for (size_t i : train) by_camera[capture.frames[i].camera].push_back(i);
    std::vector<size_t> train_cameras;
    std::vector<std::vector<size_t>> train_of_camera(capture.cameras.size());
    for (auto& [c, frames] : by_camera) { train_cameras.push_back(c); train_of_camera[c] = frames; }

    FitState state;
    state.raw = params.raw();
    state.m.assign(params.size(), 0.0);
    state.v.assign(params.size(), 0.0);
    state.cache_raw = state.raw;
    state.average.assign(params.size(), 0.0);
    Pcg32 rng(HashCombine(o.seed, 0x737461676531ULL));
    int resumed_from = 0;
    if (control.resume && !o.checkpoint.empty() && std::filesystem::exists(o.checkpoint)) {
        GROOMLIGHT_ASSIGN_OR_RETURN(state, ReadCheckpoint(o.checkpoint, params.size()));
        rng.Restore(state.rng_state, state.rng_inc);
        params.raw() = state.raw;
        log->info("stage 1: resuming from {} at iteration {}", o.checkpoint.string(), state.iteration);
        resumed_from = state.iteration;
    }

    std::vector<std::unique_ptr<CameraCache>> caches(capture.cameras.size());
    std::vector<bool> camera_used(capture.cameras.size(), false);
    for (size_t i : train) camera_used[capture.frames[i].camera] = true;
    for (size_t i : held) camera_used[capture.frames[i].camera] = true;
    Stage1Result result;
    result.resumed_from = resumed_from;
    // (Re)traces the cameras marked in `which` (all used ones by default) under cache_raw.
    auto rebuild = [&](int refresh_index, const std::vector<bool>* which = nullptr,
                       const std::vector<bool>* lights = nullptr) {
        Stage1Params at = params;
        at.raw() = state.cache_raw;
        for (size_t c = 0; c < caches.size(); ++c)
            if (which ? (*which)[c] : camera_used[c])
                caches[c] = std::make_unique<CameraCache>(CameraCache::Build(
                    ctx, at, capture.cameras[c], c, o.cache_spp, HashCombine(o.seed, 1000 + uint64_t(refresh_index)), lights));
        size_t bytes = 0;
        for (const auto& c : caches) if (c) bytes += c->bytes();
        result.cache_bytes = std::max(result.cache_bytes, bytes);
    };
    // Re-trace mode: only the frames' cameras, shadow rays only to the frames' lights.
    auto retrace_for = [&](const std::vector<size_t>& frames, int refresh_index) {
        std::vector<bool> cams(capture.cameras.size(), false), lights(capture.lights.size(), false);
        for (size_t i : frames) { cams[capture.frames[i].camera] = true; lights[capture.frames[i].light] = true; }
        state.cache_raw = params.raw();
        rebuild(refresh_index, &cams, &lights);
    };
    bool have_cache = false;
    if (state.iteration > 0 && !o.retrace_every_iteration) { rebuild(state.refreshes - 1); have_cache = true; }
    auto validate = [&]() {
        if (held.empty()) return 0.0;
        if (o.retrace_every_iteration) retrace_for(held, state.refreshes++);
        double sum = 0;
        int n = 0;
        for (size_t i : held) {
            const capture::Frame& f = capture.frames[i];
            capture::Image est = EstimateImage(ctx, params, *caches[f.camera], f.light);
            for (float& x : est.pixels) x *= float(f.exposure);
            auto e = metrics::CompareMasked(est, images[i], masks[i]);
            if (e.ok()) { sum += e->psnr_db; ++n; }
        }
        return n ? sum / n : 0.0;
    };

    double spread = 0, loss = 0;
    std::vector<double> run_losses;  // this run's batch losses (for the divergence check)
    // The state at the start of iteration `iteration`: parameters, moments, RNG.
    auto write_checkpoint = [&](int iteration) -> Status {
        FitState snap = state;
        snap.iteration = iteration;
        snap.raw = params.raw();
        snap.rng_state = rng.state();
        snap.rng_inc = rng.increment();
        GROOMLIGHT_RETURN_IF_ERROR(WriteCheckpoint(o.checkpoint, selection, snap));
        if (control.checkpointed) control.checkpointed(iteration);
        return Status();
    };
    for (; state.iteration < o.iterations; ++state.iteration) {
        if (control.cancel && control.cancel->load()) {
            // A checkpoint of exactly here, so that a pause or a shutdown loses no iteration.
            if (o.checkpoint_every > 0 && !o.checkpoint.empty() && state.iteration > 0) {
                GROOMLIGHT_RETURN_IF_ERROR(write_checkpoint(state.iteration));
            }
            return absl::CancelledError(StrCat("stage 1 cancelled at iteration ", state.iteration));
        }
        int it = state.iteration;
        if (!o.retrace_every_iteration && (!have_cache || (o.refresh_every > 0 && it % o.refresh_every == 0) ||
                                           spread > o.refresh_spread)) {
            state.cache_raw = params.raw();
            rebuild(state.refreshes++);
            have_cache = true;
            ++result.cache_refreshes;
        }
        // Batch: `batch_cameras` random training cameras, the images spread over them, distinct
        // frames per camera (partial Fisher-Yates).
        std::vector<size_t> chosen;
        {
            std::vector<size_t> cams = train_cameras;
            size_t nc = std::min(cams.size(), size_t(std::max(1, o.batch_cameras)));
            for (size_t i = 0; i < nc; ++i) std::swap(cams[i], cams[i + rng.NextBounded(uint32_t(cams.size() - i))]);
            for (size_t i = 0; i < nc; ++i) {
                std::vector<size_t> frames = train_of_camera[cams[i]];  // a copy: nothing carries over (resume)
                size_t want = std::min(frames.size(), size_t(o.batch) / nc + (i < size_t(o.batch) % nc ? 1 : 0));
                for (size_t j = 0; j < want; ++j) {
                    std::swap(frames[j], frames[j + rng.NextBounded(uint32_t(frames.size() - j))]);
                    chosen.push_back(frames[j]);
                }
            }
        }
        if (o.retrace_every_iteration) {
            retrace_for(chosen, state.refreshes++);
            ++result.cache_refreshes;
        }
        std::vector<LossImage> batch;
        for (size_t i : chosen) {
            const capture::Frame& f = capture.frames[i];
            batch.push_back({caches[f.camera].get(), f.light, &images[i], &masks[i], f.exposure});
        }
        EngineResult r = EvaluateLoss(ctx, params, batch, o.loss, true);
        r.loss += Smoothness(params, params.sigma_offset(), sigma_size, o.smooth_sigma, &r.grad);
        if (o.variant == Variant::kFull)
            r.loss += Smoothness(params, params.rotation_offset(), rot_size, o.smooth_rotation, &r.grad);
        if (!std::isfinite(r.loss))
            return absl::InternalError(StrCat("stage 1: the loss is not finite at iteration ", it,
                                              " (last checkpoint kept: ", o.checkpoint.string(), ")"));
        for (size_t i = 0; i < r.grad.size(); ++i)
            if (!std::isfinite(r.grad[i]))
                return absl::InternalError(StrCat("stage 1: non-finite gradient at iteration ", it, " in the ",
                                                  GroupName(params.GroupOf(i)), " group (last checkpoint kept: ",
                                                  o.checkpoint.string(), ")"));
        loss = r.loss;
        run_losses.push_back(loss);
        spread = r.log_weight_spread;
        log->debug("stage 1: iteration {} loss {:.6g} beta_m {:.4f} beta_n {:.4f} eta {:.4f} spread {:.3f}", it, r.loss,
                   params.beta_m(), params.beta_n(), params.eta(), spread);
        // Adam with an exponential learning-rate decay.
        double decay = std::pow(o.final_lr_fraction, double(it) / std::max(1, o.iterations - 1));
        const double b1 = 0.9, b2 = 0.999, eps = 1e-8;
        double c1 = 1 - std::pow(b1, it + 1), c2 = 1 - std::pow(b2, it + 1);
        for (size_t i = 0; i < params.size(); ++i) {
            Group g = params.GroupOf(i);
            if (frozen(g)) continue;
            state.m[i] = b1 * state.m[i] + (1 - b1) * r.grad[i];
            state.v[i] = b2 * state.v[i] + (1 - b2) * r.grad[i] * r.grad[i];
            params.raw()[i] -= lr_of(g) * decay * (state.m[i] / c1) / (std::sqrt(state.v[i] / c2) + eps);
        }
        // Tail averaging (Polyak-Ruppert): the mean of the iterates over the last part of the run
        // cancels most of the gradient noise that the iterates still carry.
        if (it >= int(o.average_from * o.iterations)) {
            ++state.averaged;
            for (size_t i = 0; i < params.size(); ++i) state.average[i] += (params.raw()[i] - state.average[i]) / state.averaged;
        }
        Stage1Progress prog{it + 1, o.iterations, loss, 0, 0, 0};
        bool last = it + 1 == o.iterations;
        if (o.validate_every > 0 && ((it + 1) % o.validate_every == 0 || last)) {
            prog.heldout_psnr_db = result.heldout_psnr_db = validate();
            if (prog.heldout_psnr_db > state.best_psnr + 0.01) { state.best_psnr = prog.heldout_psnr_db; state.stale = 0; }
            else ++state.stale;
        }
        prog.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        prog.eta_s = prog.elapsed_s / (it + 1) * (o.iterations - it - 1);
        if (control.progress) control.progress(prog);
        if (o.checkpoint_every > 0 && !o.checkpoint.empty() && (it + 1) % o.checkpoint_every == 0) {
            GROOMLIGHT_RETURN_IF_ERROR(write_checkpoint(it + 1));
        }
        if (o.patience > 0 && state.stale >= o.patience) {
            log->info("stage 1: held-out PSNR plateaued at iteration {}", it + 1);
            ++state.iteration;
            break;
        }
    }
    if (state.averaged > 0) params.raw() = state.average;
    if (o.validate_every > 0 && state.averaged > 0) result.heldout_psnr_db = validate();
    result.params = params;
    result.point_uvw = ctx.point_uvw;
    result.iterations_run = state.iteration;
    result.final_loss = loss;
    // Divergence shows as a batch loss that ends higher than it began (means of 10, for the noise).
    const size_t n = std::min<size_t>(10, run_losses.size());
    for (size_t i = 0; i < n; ++i) {
        result.initial_loss_mean += run_losses[i] / double(n);
        result.final_loss_mean += run_losses[run_losses.size() - n + i] / double(n);
    }
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
}

}  // namespace

StatusOr<Stage1Result> FitStage1(const capture::Capture& capture, const Stage1Options& o, const Stage1Control& control) {
    auto start = std::chrono::steady_clock::now();
    auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
    auto log = GetLogger("core.fit");
    // Read everything once and check it before any long work.
    GROOMLIGHT_ASSIGN_OR_RETURN(FrameData frame_data, scene::ReadFrames(capture));
    GROOMLIGHT_ASSIGN_OR_RETURN(CaptureScene loaded, scene::LoadCaptureScene(capture));
    GROOMLIGHT_RETURN_IF_ERROR(scene::CheckFitInputs(capture, loaded.strands, frame_data));
    GROOMLIGHT_ASSIGN_OR_RETURN(geometry::ScalpMap map,
                                geometry::ScalpMap::Build(loaded.strands, loaded.head ? &*loaded.head : nullptr));
    std::vector<Vec3f> point_uvw = map.MapPoints(loaded.strands);
    FitInputs in{frame_data, loaded, point_uvw};
    const std::vector<bool> none(capture.lights.size(), false);

    // Held-back lights for the selection: every n-th training light (counted from the middle of
    // the first n), never the capture's held-out lights, which score the result.
    std::vector<bool> held_back(capture.lights.size(), false);
    std::vector<bool> scored(capture.frames.size(), false);
    int scored_frames = 0;
    if (o.variant == Variant::kFull && o.select_correctives && !o.retrace_every_iteration) {
        const FrameSplit split(capture);
        const std::set<size_t>& train_lights = split.train_lights();
        for (size_t l : scene::EveryNth(train_lights, o.selection_light_every)) held_back[l] = true;
        for (size_t i = 0; i < capture.frames.size(); ++i) {
            // Held-back lights are training lights, so these frames are training frames.
            scored[i] = split.IsTrain(i) && held_back[capture.frames[i].light];
            scored_frames += scored[i];
        }
        if (train_lights.size() < 3 || scored_frames == 0) held_back = none;
    }
    if (held_back == none) return RunFit(capture, in, o, control, none);

    // Whether the correctives pay (DESIGN 4.5): nocorr and full fitted without the held-back
    // lights and scored on their frames by fresh renders with common random numbers, so that
    // the render noise cancels in the comparison; then the chosen variant on every frame. The
    // three phases share the checkpoint, which says which phase it holds and what the phases
    // before it scored, so a resumed fit continues in the phase it was stopped in.
    const int total = 3 * o.iterations;
    auto phase_control = [&](int phase, bool resume) {
        Stage1Control c = control;
        c.resume = resume;
        const int offset = phase * o.iterations;
        double before = elapsed();
        if (control.progress)
            c.progress = [&control, offset, total, before](const Stage1Progress& p) {
                Stage1Progress q = p;
                q.iteration = p.iteration + offset;
                q.total = total;
                q.elapsed_s = before + p.elapsed_s;
                q.eta_s = q.iteration > 0 ? q.elapsed_s / q.iteration * (total - q.iteration) : 0;
                control.progress(q);
            };
        if (control.checkpointed) c.checkpointed = [&control, offset](int iteration) { control.checkpointed(iteration + offset); };
        return c;
    };
    SelectionState sel;
    sel.phase = 0;
    if (control.resume && !o.checkpoint.empty() && std::filesystem::exists(o.checkpoint)) {
        GROOMLIGHT_ASSIGN_OR_RETURN(sel, PeekCheckpointSelection(o.checkpoint));
    }
    const int resume_phase = control.resume ? sel.phase : -1;
    int resumed_from = 0;
    for (int phase = sel.phase; phase < 2; ++phase) {
        Stage1Options so = o;
        so.variant = phase == 0 ? Variant::kNoCorr : Variant::kFull;
        so.validate_every = 0;
        so.patience = 0;
        sel.phase = phase;
        GROOMLIGHT_ASSIGN_OR_RETURN(Stage1Result r, RunFit(capture, in, so, phase_control(phase, phase == resume_phase), held_back, sel));
        if (phase == resume_phase && r.resumed_from > 0) resumed_from = phase * o.iterations + r.resumed_from;
        GROOMLIGHT_ASSIGN_OR_RETURN(HeldOutScore s, RenderFrames(capture, loaded, r.params, point_uvw, scored, o.selection_spp,
                                                                 o.bounces, o.rr_depth, HashCombine(o.seed, 0x73656c), &frame_data));
        (phase == 0 ? sel.choice.nocorr_db : sel.choice.full_db) = s.mean_psnr_db;
    }
    CorrectiveChoice& choice = sel.choice;
    if (sel.phase < 2) {  // both scored just now: decide
        choice.kept = choice.full_db >= choice.nocorr_db + o.corrective_tolerance_db;
        sel.phase = 2;
    }
    choice.tried = true;
    choice.frames = scored_frames;
    log->info("stage 1: correctives {} (held-back frames {:.3f} dB with, {:.3f} dB without, {} frames)",
              choice.kept ? "kept" : "dropped", choice.full_db, choice.nocorr_db, choice.frames);
    Stage1Options fo = o;
    fo.variant = choice.kept ? Variant::kFull : Variant::kNoCorr;
    GROOMLIGHT_ASSIGN_OR_RETURN(Stage1Result result,
                                RunFit(capture, in, fo, phase_control(2, resume_phase == 2), none, sel));
    if (resume_phase == 2 && result.resumed_from > 0) resumed_from = 2 * o.iterations + result.resumed_from;
    result.resumed_from = resumed_from;
    result.correctives = choice;
    result.seconds = elapsed();
    return result;
}

}  // namespace groomlight::stage1
