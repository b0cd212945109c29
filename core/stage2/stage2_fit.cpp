#include "core/stage2/stage2_fit.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <set>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/log.h"
#include "core/base/rng.h"
#include "core/base/strings.h"
#include "core/scene/capture_validation.h"
#include "core/scene/frame_split.h"
#include "core/stage1/stage1_fit.h"
#include "core/geometry/scalp_map.h"
#include "core/parallel/communicator.h"
#include "core/render/path_tracer.h"
#include "core/splat/sh.h"
#include "core/stage2/light_visibility.h"
#include "core/stage2/residual_operator.h"
#include "core/stage2/solvers.h"

namespace groomlight::stage2 {

namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// Frames of one role with their targets, rows in the operator's order.
struct FrameSet {
    std::vector<size_t> capture_frames, lights;
    std::vector<ResidualFrame> frames;
    Vector b;  ///< target: observed - exposure x stage 1 (or observed for whole_image)
    Vector stage1;  ///< exposure x stage-1 render at the rows (zero for whole_image)
};

// Gaussians and per-camera weights for one strand fraction (shared by the candidates using it).
struct SplatSetup {
    splat::StrandGaussians gaussians;
    std::vector<SplatCamera> cameras;
    std::vector<std::shared_ptr<const std::vector<float>>> visibility;  ///< per capture light, when shadowed

    // The frames of a set with this setup's visibility attached.
    std::vector<ResidualFrame> Frames(const FrameSet& set) const {
        std::vector<ResidualFrame> out = set.frames;
        if (!visibility.empty())
            for (size_t n = 0; n < out.size(); ++n) out[n].visibility = visibility[set.lights[n]];
        return out;
    }
};

double PsnrOfMse(double mse) { return mse > 0 ? 10 * std::log10(1.0 / mse) : 99.0; }

// MSE per frame of the set's stage-1 image plus the residual `y` at its rows (y == nullptr:
// stage 1 alone). Radiance is never negative: a signed residual is clipped where it would make it so.
std::vector<double> FrameMse(const ResidualOperator& op, const FrameSet& set, const Vector* y,
                             const parallel::Communicator* comm) {
    std::vector<double> sums(2 * set.frames.size(), 0.0);  // per frame: squared error, rows (this rank's)
    for (size_t n = 0; n < set.frames.size(); ++n) {
        size_t r0 = op.row_offset(n), r1 = op.row_offset(n + 1);
        double e = 0;
        for (size_t r = r0; r < r1; ++r) {
            double predicted = y ? std::max(0.0, set.stage1[r] + (*y)[r]) : set.stage1[r];
            double d = predicted - (set.b[r] + set.stage1[r]);
            e += d * d;
        }
        sums[2 * n] = e;
        sums[2 * n + 1] = double(r1 - r0);
    }
    if (comm) comm->SumInPlace(sums);
    std::vector<double> mse(set.frames.size(), 0.0);
    for (size_t n = 0; n < mse.size(); ++n) mse[n] = sums[2 * n] / std::max(1.0, sums[2 * n + 1]);
    return mse;
}

// The MSE whose PSNR is the mean of the frames' PSNRs (their geometric mean): what the held-out
// score averages, so that a dim frame made much worse counts as much as it does there.
double GeometricMeanMse(const std::vector<double>& mse) {
    double log_sum = 0;
    for (double e : mse) log_sum += std::log(std::max(e, 1e-30));
    return mse.empty() ? 0.0 : std::exp(log_sum / double(mse.size()));
}

bool SameModel(const ResidualConfig& a, const ResidualConfig& b) {
    return a.view_degree == b.view_degree && a.light_degree == b.light_degree && a.anchors == b.anchors &&
        a.strand_fraction == b.strand_fraction;
}

bool SameCandidate(const Candidate& c, const ResidualConfig& config, double ridge) {
    return SameModel(c.config, config) && c.ridge == ridge;
}

json CandidateJson(const Candidate& c) {
    return {{"view_degree", c.config.view_degree},
            {"light_degree", c.config.light_degree},
            {"anchors", c.config.anchors},
            {"strand_fraction", c.config.strand_fraction},
            {"ridge", c.ridge},
            {"coefficients", c.coefficients},
            {"validation_psnr_db", c.validation_psnr_db},
            {"validation_gain_db", c.validation_gain_db},
            {"iterations", c.iterations},
            {"best_iteration", c.best_iteration},
            {"seconds", c.seconds}};
}

Status WriteCheckpoint(const fs::path& path, const std::vector<Candidate>& done) {
    json j = {{"format", "groomlight.stage2-checkpoint/2"}, {"candidates", json::array()}};
    for (const Candidate& c : done) j["candidates"].push_back(CandidateJson(c));
    std::string text = j.dump(1);
    return WriteFileBytesAtomically(path, text.data(), text.size());
}

StatusOr<std::vector<Candidate>> ReadCheckpoint(const fs::path& path, const ResidualConfig& base) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    json j = json::parse(bytes.begin(), bytes.end(), nullptr, false);
    if (!j.is_object() || j.value("format", "") != "groomlight.stage2-checkpoint/2")
        return absl::InvalidArgumentError(StrCat(path.string(), ": not a stage-2 checkpoint"));
    std::vector<Candidate> out;
    try {
        for (const json& e : j.at("candidates")) {
            Candidate c;
            c.config = base;
            c.config.view_degree = e.at("view_degree");
            c.config.light_degree = e.at("light_degree");
            c.config.anchors = e.at("anchors");
            c.config.strand_fraction = e.at("strand_fraction");
            c.ridge = e.at("ridge");
            c.coefficients = e.at("coefficients");
            c.validation_psnr_db = e.at("validation_psnr_db");
            c.validation_gain_db = e.at("validation_gain_db");
            c.iterations = e.at("iterations");
            c.best_iteration = e.at("best_iteration");
            c.seconds = e.at("seconds");
            out.push_back(c);
        }
    } catch (const json::exception& e) { return absl::InvalidArgumentError(StrCat(path.string(), ": ", e.what())); }
    return out;
}

}  // namespace

namespace {

Status CheckOptions(const Stage2Options& o) {
    for (int d : o.view_degrees)
        if (d < 0 || d > 3) return absl::InvalidArgumentError("stage2: view degrees must be in 0..3");
    for (int d : o.light_degrees)
        if (d < 0 || d > 3) return absl::InvalidArgumentError("stage2: light degrees must be in 0..3");
    for (int k : o.anchor_counts)
        if (k < 1 || k > 64) return absl::InvalidArgumentError("stage2: anchor counts must be in 1..64");
    for (double f : o.strand_fractions)
        if (!(f > 0 && f <= 1)) return absl::InvalidArgumentError("stage2: strand fractions must be in (0, 1]");
    if (o.select &&
        (o.view_degrees.empty() || o.light_degrees.empty() || o.anchor_counts.empty() || o.strand_fractions.empty()))
        return absl::InvalidArgumentError("stage2: model selection needs at least one value of every knob");
    return Status();
}

enum Role { kSolve, kValidate, kTest };

// One stage-2 fit, step by step: frame roles, stage-1 targets, the operator's rows, candidate
// solves, the model selection, the final model and its held-out score.
class Stage2Fit {
public:
    Stage2Fit(const capture::Capture& capture, const stage1::Stage1Params& stage1, const Stage2Options& o,
              const Stage2Control& control)
        : capture_(capture), stage1_(stage1), o_(o), control_(control), split_(capture),
          start_(std::chrono::steady_clock::now()), log_(GetLogger("core.stage2")),
          rows_(parallel::ShareOf(control.comm)) {}

    StatusOr<Stage2Result> Run() {
        GROOMLIGHT_RETURN_IF_ERROR(CheckOptions(o_));
        ridge_ = o_.ridge;
        // Everything read and checked before long work.
        GROOMLIGHT_ASSIGN_OR_RETURN(scene::FrameData data, scene::ReadFrames(capture_));
        GROOMLIGHT_ASSIGN_OR_RETURN(scene_, scene::LoadCaptureScene(capture_));
        GROOMLIGHT_RETURN_IF_ERROR(scene::CheckFitInputs(capture_, scene_.strands, data));
        GROOMLIGHT_RETURN_IF_ERROR(AssignRoles());
        result_.whole_image = o_.whole_image;
        GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<capture::Image> targets, RenderStage1Targets());
        GROOMLIGHT_RETURN_IF_ERROR(BuildRows(data, targets));
        GROOMLIGHT_RETURN_IF_ERROR(ResumeCandidates());
        ResidualConfig chosen = o_.model;
        if (o_.select) { GROOMLIGHT_ASSIGN_OR_RETURN(chosen, Select()); }
        GROOMLIGHT_RETURN_IF_ERROR(FinishModel(chosen));
        ScoreHeldOut(chosen);
        result_.seconds = Elapsed();
        log_->info("stage 2: chose {} ({} coefficients; the paper's configuration: {}), held-out {:.2f} -> {:.2f} dB",
                   chosen.ToString(), result_.model.coeffs().size(), result_.paper_coefficients,
                   result_.heldout_psnr_stage1_db, result_.heldout_psnr_db);
        return std::move(result_);
    }

private:
    // A solve's coefficients and per-iteration record, kept while its candidate may be picked.
    struct Solved {
        Vector x;
        std::vector<SolveStep> history;
    };

    double Elapsed() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }
    bool Cancelled() const { return control_.cancel && control_.cancel->load(); }
    void Report(const std::string& phase, int step, int total, double loss, double psnr) const {
        if (!control_.progress) return;
        Stage2Progress p;
        p.phase = phase;
        p.step = step;
        p.total = total;
        p.loss = loss;
        p.heldout_psnr_db = psnr;
        p.elapsed_s = Elapsed();
        p.eta_s = step > 0 ? p.elapsed_s * double(total - step) / double(step) : 0;
        control_.progress(p);
    }

    // Training frames solve; every n-th training light and every m-th training camera are held
    // back for stopping and selection; the capture's held-out frames (novel views, novel
    // lights) score the result.
    Status AssignRoles() {
        const std::set<size_t>& train_lights = split_.train_lights();
        const std::set<size_t>& train_cameras = split_.train_cameras();
        if (train_lights.size() < 2) return absl::InvalidArgumentError("stage2: needs at least two training lights");
        std::set<size_t> validation_lights = scene::EveryNth(train_lights, o_.validation_light_every);
        if (validation_lights.empty()) validation_lights.insert(*train_lights.rbegin());
        std::set<size_t> validation_cameras;
        if (o_.validation_camera_every > 0 && train_cameras.size() >= 3)
            validation_cameras = scene::EveryNth(train_cameras, o_.validation_camera_every);
        role_.assign(capture_.frames.size(), -1);
        for (size_t i = 0; i < capture_.frames.size(); ++i) {
            const capture::Frame& f = capture_.frames[i];
            if (f.back_lit) continue;
            bool held_back = validation_lights.count(f.light) || validation_cameras.count(f.camera);
            role_[i] = split_.IsTest(i) ? kTest : (held_back ? kValidate : kSolve);
        }
        return Status();
    }

    // The frame's light with its fitted gain.
    capture::PointLight GainedLight(size_t frame) const {
        const size_t light = capture_.frames[frame].light;
        return stage1_.GainedLight(capture_.lights[light], light);
    }

    // Stage-1 renders, one OLAT pass per camera and role (training at target_spp, held-out at
    // eval_spp); deterministic per camera. An OLAT pass shares its camera paths between lights,
    // so its noise is common to them: held-back frames get their own pass, or the solve's fit
    // of that noise would look like a gain on them.
    StatusOr<std::vector<capture::Image>> RenderStage1Targets() {
        GROOMLIGHT_ASSIGN_OR_RETURN(geometry::ScalpMap map,
                                    geometry::ScalpMap::Build(scene_.strands, scene_.head_or_null()));
        const render::HairMaterial material = stage1_.ToMaterial(map.MapPoints(scene_.strands));
        std::vector<capture::Image> images(capture_.frames.size());
        std::vector<std::vector<size_t>> groups;  // frame indices sharing a camera and role
        for (size_t c = 0; c < capture_.cameras.size(); ++c) {
            for (int r : {kSolve, kValidate, kTest}) {
                std::vector<size_t> g;
                for (size_t i = 0; i < capture_.frames.size(); ++i)
                    if (role_[i] == r && capture_.frames[i].camera == c && !(o_.whole_image && r != kTest))
                        g.push_back(i);
                if (!g.empty()) groups.push_back(g);
            }
        }
        int done = 0;
        for (const auto& g : groups) {
            if (Cancelled()) return absl::CancelledError("stage 2 cancelled while rendering targets");
            const capture::Frame& f0 = capture_.frames[g[0]];
            const bool test = role_[g[0]] == kTest;
            std::vector<capture::PointLight> lights;
            for (size_t i : g) lights.push_back(GainedLight(i));
            render::RenderSettings rs;
            rs.spp = test ? o_.eval_spp : o_.target_spp;
            rs.max_bounces = o_.bounces;
            rs.rr_depth = o_.rr_depth;
            rs.head_albedo = stage1::HeadAlbedoFor(capture_, stage1_);
            rs.head_texture = scene_.head_texture.get();
            rs.rows = rows_;
            rs.seed = HashCombine(o_.seed, HashCombine(f0.camera, test ? 2 : role_[g[0]] == kValidate ? 3 : 1));
            GROOMLIGHT_ASSIGN_OR_RETURN(
                auto rendered, render::RenderOlat(*scene_.scene, material, capture_.cameras[f0.camera], lights, rs));
            for (size_t k = 0; k < g.size(); ++k) images[g[k]] = std::move(rendered[k]);
            Report("targets", ++done, int(groups.size()), 0, 0);
        }
        result_.target_seconds = Elapsed();
        return images;
    }

    // The operator's rows (masked pixels) and targets: observed minus exposure x stage 1.
    Status BuildRows(const scene::FrameData& data, const std::vector<capture::Image>& stage1_images) {
        for (size_t i = 0; i < capture_.frames.size(); ++i) {
            if (role_[i] < 0) continue;
            const capture::Frame& f = capture_.frames[i];
            FrameSet& s = sets_[role_[i]];
            ResidualFrame rf;
            rf.camera = f.camera;
            rf.light = GainedLight(i);
            rf.exposure = f.exposure;
            const capture::Image& mask = data.masks[i];
            const capture::Image& obs = data.images[i];
            const capture::Image* s1 = stage1_images[i].pixels.empty() ? nullptr : &stage1_images[i];
            for (int y = 0; y < mask.height; ++y) {
                if (!rows_.OwnsRow(y)) continue;
                for (int x = 0; x < mask.width; ++x) {
                    if (mask.at(x, y, 0) <= 0.5f) continue;
                    rf.pixels.push_back(uint32_t(y) * uint32_t(mask.width) + uint32_t(x));
                    for (int c = 0; c < 3; ++c) {
                        double pbr = s1 ? f.exposure * double(s1->at(x, y, c)) : 0.0;
                        double t = double(obs.at(x, y, c)) - pbr;
                        if (!std::isfinite(t))
                            return absl::InvalidArgumentError(
                                StrCat("/frames/", i, "/image: non-finite pixel at ", x, ",", y));
                        s.b.push_back(t);
                        s.stage1.push_back(pbr);
                    }
                }
            }
            s.capture_frames.push_back(i);
            s.lights.push_back(f.light);
            s.frames.push_back(std::move(rf));
        }
        if (sets_[kSolve].frames.empty()) return absl::InvalidArgumentError("stage2: no training frames");
        return Status();
    }

    // Gaussians, per-camera weights and light visibility for one strand fraction (made once).
    const SplatSetup& SetupFor(double fraction) {
        auto& slot = setups_[fraction];
        if (slot) return *slot;
        slot = std::make_unique<SplatSetup>();
        ResidualConfig c = o_.model;
        c.strand_fraction = fraction;
        slot->gaussians = splat::BuildStrandGaussians(scene_.strands, capture_.hair.radius, c.gaussian_options());
        slot->cameras = BuildSplatCameras(slot->gaussians, capture_.cameras);
        if (o_.shadowed) {
            slot->visibility.resize(capture_.lights.size());
            for (const FrameSet& fs : sets_)
                for (size_t l : fs.lights)
                    if (!slot->visibility[l])
                        slot->visibility[l] = std::make_shared<const std::vector<float>>(
                            PointLightVisibility(*scene_.scene, slot->gaussians, capture_.lights[l].position));
        }
        return *slot;
    }

    // The least-squares problem of one candidate on the solve frames: block-Jacobi where the
    // blocks fit the budget (Jacobi otherwise) and a Sobolev ridge, heavier on high bands.
    LeastSquaresProblem Problem(const ResidualConfig& config, double ridge, const ResidualOperator& A) const {
        LeastSquaresProblem p;
        p.cols = A.cols();
        p.b = &sets_[kSolve].b;
        p.apply = [&A](const Vector& x, Vector& y) { A.Apply(x, y); };
        p.adjoint = [&A](const Vector& y, Vector& x) { A.ApplyAdjoint(y, x); };
        if (control_.comm && control_.comm->size() > 1)
            p.sum_over_ranks = [comm = control_.comm](Vector& v) { comm->SumInPlace(v); };
        auto summed = [&p](Vector v) {
            if (p.sum_over_ranks) p.sum_over_ranks(v);
            return v;
        };
        p.rows = size_t(summed({double(A.rows())})[0]);
        if (A.cols() * A.block_size() <= o_.block_preconditioner_limit) {
            p.block = A.block_size();
            p.blocks = summed(A.ApproxBlockDiagonal());
            p.diagonal.resize(p.cols);
            for (size_t q = 0; q < p.cols; ++q) p.diagonal[q] = p.blocks[q * p.block + q % p.block];
        } else {
            p.diagonal = summed(A.ApproxDiagonal());
        }
        double mean = 0;
        size_t seen = 0;
        for (double d : p.diagonal)
            if (d > 0) {
                mean += d;
                ++seen;
            }
        mean = seen ? mean / double(seen) : 1.0;
        p.ridge.resize(p.cols);
        const int nv = config.nv(), nl = config.nl();
        for (size_t q = 0; q < p.cols; ++q) {
            int jv = int((q / size_t(nl)) % size_t(nv)), jl = int(q % size_t(nl));
            int lv = splat::ShBand(jv), ll = splat::ShBand(jl);
            p.ridge[q] = ridge * mean * (1 + lv * (lv + 1) + ll * (ll + 1));
        }
        return p;
    }

    Status Solve(const ResidualConfig& config, double ridge, Candidate& cand, Solved* out, bool final_solve) {
        auto t0 = std::chrono::steady_clock::now();
        const SplatSetup& su = SetupFor(config.strand_fraction);
        ResidualOperator A(config, su.gaussians, su.cameras, su.Frames(sets_[kSolve]));
        ResidualOperator V(config, su.gaussians, su.cameras, su.Frames(sets_[kValidate]));
        LeastSquaresProblem p = Problem(config, ridge, A);
        Vector yv;
        SolveControl sc;
        sc.max_iterations = o_.max_iterations;
        sc.patience = o_.patience;
        sc.cancel = control_.cancel;
        // Stopping and selection score the held-back frames as the held-out ones are scored.
        sc.validate = [&](const Vector& x) {
            V.Apply(x, yv);
            return GeometricMeanMse(FrameMse(V, sets_[kValidate], &yv, control_.comm));
        };
        sc.progress = [&](int, double train, double held) {
            Report(final_solve ? "solve" : "select", evaluated_, planned_, train, PsnrOfMse(held));
        };
        SolveResult r = o_.solver == Solver::kCgls ? SolveCgls(p, sc) : SolveAdam(p, sc, AdamOptions{});
        if (r.cancelled) return absl::CancelledError("stage 2 cancelled");
        for (double v : r.x)
            if (!std::isfinite(v))
                return absl::InternalError(StrCat("stage 2: non-finite coefficients in ", config.ToString()));
        result_.passes += r.iterations;
        cand.config = config;
        cand.ridge = ridge;
        cand.coefficients = p.cols;
        cand.validation_psnr_db = PsnrOfMse(r.heldout_loss);
        cand.validation_gain_db =
            r.history.empty() ? 0.0 : cand.validation_psnr_db - PsnrOfMse(r.history.front().heldout_loss);
        cand.iterations = r.iterations;
        cand.best_iteration = r.best_iteration;
        cand.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (out) {
            out->x = std::move(r.x);
            out->history = std::move(r.history);
        }
        return Status();
    }

    Status ResumeCandidates() {
        if (!control_.resume || o_.checkpoint.empty() || !fs::exists(o_.checkpoint)) return Status();
        GROOMLIGHT_ASSIGN_OR_RETURN(done_, ReadCheckpoint(o_.checkpoint, o_.model));
        log_->info("stage 2: resuming with {} candidates done", done_.size());
        return Status();
    }

    // At the current ridge and within the tolerance of the best candidate at it.
    bool WithinOfBest(const Candidate& c) const {
        double best = -1e30;
        for (const Candidate& d : done_)
            if (d.ridge == ridge_) best = std::max(best, d.validation_psnr_db);
        return c.ridge == ridge_ && c.validation_psnr_db >= best - o_.tolerance_db;
    }

    // A candidate at the current ridge: found among those done, or solved (and checkpointed).
    StatusOr<const Candidate*> Evaluate(const ResidualConfig& config) {
        for (const Candidate& c : done_)
            if (SameCandidate(c, config, ridge_)) return &c;
        Candidate cand;
        Solved solved;
        GROOMLIGHT_RETURN_IF_ERROR(Solve(config, ridge_, cand, &solved, false));
        kept_[done_.size()] = std::move(solved);
        ++evaluated_;
        log_->info("stage 2: {} ridge {} -> {:.2f} dB held-back, {} coefficients, {} iterations", config.ToString(),
                   ridge_, cand.validation_psnr_db, cand.coefficients, cand.iterations);
        done_.push_back(cand);
        // A candidate out of the tolerance of the best at its ridge is never picked.
        for (auto it = kept_.begin(); it != kept_.end();)
            it = done_[it->first].ridge != ridge_ || WithinOfBest(done_[it->first]) ? std::next(it) : kept_.erase(it);
        if (!o_.checkpoint.empty() && (!control_.comm || control_.comm->is_root()))
            GROOMLIGHT_RETURN_IF_ERROR(WriteCheckpoint(o_.checkpoint, done_));
        return &done_.back();
    }

    // Lowers one knob of `current`: every value of it, then the smallest within the tolerance.
    Status Descend(const std::vector<int>& values, int ResidualConfig::*knob, ResidualConfig& current) {
        std::vector<int> sorted = values;
        std::sort(sorted.begin(), sorted.end());
        for (int v : sorted) {
            if (Cancelled()) return absl::CancelledError("stage 2 cancelled");
            ResidualConfig c = current;
            c.*knob = v;
            GROOMLIGHT_RETURN_IF_ERROR(Evaluate(c).status());
        }
        for (int v : sorted) {
            ResidualConfig c = current;
            c.*knob = v;
            for (const Candidate& d : done_)
                if (SameCandidate(d, c, ridge_) && WithinOfBest(d)) {
                    current = c;
                    return Status();
                }
        }
        return Status();
    }

    // The ridge, on the model reached: the strongest within the tolerance of the best on the
    // held-back frames (a stronger ridge is a smaller model, as a lower degree is) is that of
    // every later candidate, and only candidates at it are picked.
    Status ChooseRidge(const ResidualConfig& current) {
        std::vector<std::pair<double, double>> scores;  // (ridge, held-back PSNR)
        for (const Candidate& d : done_)
            if (SameCandidate(d, current, ridge_)) scores.push_back({ridge_, d.validation_psnr_db});
        const double descent_ridge = ridge_;
        for (double r : o_.ridges) {
            if (Cancelled()) return absl::CancelledError("stage 2 cancelled");
            if (r == descent_ridge) continue;
            ridge_ = r;
            GROOMLIGHT_ASSIGN_OR_RETURN(const Candidate* cand, Evaluate(current));
            scores.push_back({r, cand->validation_psnr_db});
        }
        double best_db = -1e30;
        for (const auto& [r, db] : scores) best_db = std::max(best_db, db);
        ridge_ = -1;
        for (const auto& [r, db] : scores)
            if (db >= best_db - o_.tolerance_db) ridge_ = std::max(ridge_, r);
        for (auto it = kept_.begin(); it != kept_.end();)  // solves at the ridges not kept
            it = WithinOfBest(done_[it->first]) ? std::next(it) : kept_.erase(it);
        return Status();
    }

    // More strands while a step gains at least the tolerance: a step that gains less makes the
    // smaller fraction the pick, and the gains shrink with the fraction (on `demo`, 0.25 -> 0.5
    // gained 0.05 dB and 0.5 -> 1.0 lost 0.01 dB, at twice the time each).
    Status GrowStrands(const ResidualConfig& current, const std::vector<double>& larger) {
        double previous_db = -1e30;
        for (const Candidate& d : done_)
            if (SameCandidate(d, current, ridge_)) previous_db = d.validation_psnr_db;
        for (double f : larger) {
            if (Cancelled()) return absl::CancelledError("stage 2 cancelled");
            ResidualConfig c = current;
            c.strand_fraction = f;
            GROOMLIGHT_ASSIGN_OR_RETURN(const Candidate* cand, Evaluate(c));
            if (cand->validation_psnr_db < previous_db + o_.tolerance_db) break;
            previous_db = cand->validation_psnr_db;
        }
        return Status();
    }

    // Coordinate descent from the largest model on the smallest strand fraction: the view
    // degree lowered to the smallest value within the tolerance of the best so far, then the
    // light degree at that view degree, then k; the ridge on the model reached; then more
    // strands. Each step's candidates are cheaper than the last's (the degrees multiply the cost
    // of a pass), and no candidate carries both the largest degrees and every strand. Returns
    // the smallest evaluated model within the tolerance of the best.
    StatusOr<ResidualConfig> Select() {
        ResidualConfig top = o_.model;
        top.view_degree = *std::max_element(o_.view_degrees.begin(), o_.view_degrees.end());
        top.light_degree = *std::max_element(o_.light_degrees.begin(), o_.light_degrees.end());
        top.anchors = *std::max_element(o_.anchor_counts.begin(), o_.anchor_counts.end());
        top.strand_fraction = *std::min_element(o_.strand_fractions.begin(), o_.strand_fractions.end());
        std::vector<double> larger;
        for (double f : o_.strand_fractions)
            if (f != top.strand_fraction) larger.push_back(f);
        std::sort(larger.begin(), larger.end());
        planned_ = int(o_.view_degrees.size() + o_.light_degrees.size() + o_.anchor_counts.size()) - 2 +
            int(o_.ridges.size()) - 1 + int(larger.size());  // at most
        GROOMLIGHT_RETURN_IF_ERROR(Evaluate(top).status());
        ResidualConfig current = top;
        GROOMLIGHT_RETURN_IF_ERROR(Descend(o_.view_degrees, &ResidualConfig::view_degree, current));
        GROOMLIGHT_RETURN_IF_ERROR(Descend(o_.light_degrees, &ResidualConfig::light_degree, current));
        GROOMLIGHT_RETURN_IF_ERROR(Descend(o_.anchor_counts, &ResidualConfig::anchors, current));
        if (!o_.ridges.empty()) GROOMLIGHT_RETURN_IF_ERROR(ChooseRidge(current));
        GROOMLIGHT_RETURN_IF_ERROR(GrowStrands(current, larger));
        const Candidate* pick = nullptr;
        for (const Candidate& c : done_)
            if (WithinOfBest(c) && (!pick || c.coefficients < pick->coefficients)) pick = &c;
        return pick->config;
    }

    // The chosen model's coefficients: its solve in this run, or one more (deterministic)
    // solve. A residual that does not beat none on frames it was not solved on is noise
    // fitted, not appearance: it is dropped.
    Status FinishModel(const ResidualConfig& chosen) {
        Candidate final_cand;
        Solved final_solve;
        size_t chosen_index = done_.size();
        for (size_t i = 0; i < done_.size(); ++i)
            if (SameCandidate(done_[i], chosen, ridge_)) chosen_index = i;
        if (kept_.count(chosen_index)) {
            final_cand = done_[chosen_index];
            final_solve = std::move(kept_[chosen_index]);
        } else {
            GROOMLIGHT_RETURN_IF_ERROR(Solve(chosen, ridge_, final_cand, &final_solve, true));
        }
        kept_.clear();
        Vector coeffs = std::move(final_solve.x);
        result_.final_history = std::move(final_solve.history);
        if (!o_.select) done_.push_back(final_cand);
        result_.candidates = done_;
        for (size_t i = 0; i < done_.size(); ++i)
            if (SameCandidate(done_[i], chosen, ridge_)) result_.chosen = i;
        result_.ridge = ridge_;
        result_.model = ResidualModel(chosen, SetupFor(chosen.strand_fraction).gaussians.num_strands());
        result_.dropped = final_cand.validation_gain_db < o_.min_gain_db;
        if (result_.dropped) {
            log_->info("stage 2: {} gains {:.3f} dB over no residual on the held-back frames (< {} dB): dropped",
                       chosen.ToString(), final_cand.validation_gain_db, o_.min_gain_db);
            std::fill(coeffs.begin(), coeffs.end(), 0.0);
        }
        result_.model.coeffs() = std::move(coeffs);
        result_.paper_coefficients = PaperCoefficients(scene_.strands.num_strands());
        return Status();
    }

    // Held-out score: per frame PSNR in the mask, stage 1 alone and with the residual.
    void ScoreHeldOut(const ResidualConfig& chosen) {
        const FrameSet& test = sets_[kTest];
        if (test.frames.empty()) return;
        Report("evaluate", 0, 1, 0, 0);
        const SplatSetup& su = SetupFor(chosen.strand_fraction);
        ResidualOperator T(chosen, su.gaussians, su.cameras, su.Frames(test));
        Vector yt;
        T.Apply(result_.model.coeffs(), yt);
        std::vector<double> mse1 = FrameMse(T, test, nullptr, control_.comm),
                            mse2 = FrameMse(T, test, &yt, control_.comm);
        double sum1 = 0, sum2 = 0;
        for (size_t n = 0; n < test.frames.size(); ++n) {
            HeldOutFrame h;
            h.frame = test.capture_frames[n];
            h.novel_light = split_.IsNovelLight(h.frame);
            h.psnr_stage1_db = PsnrOfMse(mse1[n]);
            h.psnr_db = PsnrOfMse(mse2[n]);
            result_.heldout.push_back(h);
            sum1 += h.psnr_stage1_db;
            sum2 += h.psnr_db;
        }
        result_.heldout_frames = test.frames.size();
        result_.heldout_psnr_stage1_db = sum1 / double(test.frames.size());
        result_.heldout_psnr_db = sum2 / double(test.frames.size());
        Report("evaluate", 1, 1, 0, result_.heldout_psnr_db);
    }

    const capture::Capture& capture_;
    const stage1::Stage1Params& stage1_;
    const Stage2Options& o_;
    const Stage2Control& control_;
    const scene::FrameSplit split_;
    const std::chrono::steady_clock::time_point start_;
    std::shared_ptr<spdlog::logger> log_;
    const PixelShare rows_;  // this rank's pixel rows of every frame
    scene::CaptureScene scene_;
    std::vector<int> role_;
    FrameSet sets_[3];
    std::map<double, std::unique_ptr<SplatSetup>> setups_;
    std::vector<Candidate> done_;
    // Solves of this run by candidate index: the chosen one's is the result, so it is not
    // solved again (a candidate done before a resume is: solves are deterministic).
    std::map<size_t, Solved> kept_;
    double ridge_ = 0;
    int planned_ = 1, evaluated_ = 0;
    Stage2Result result_;
};

}  // namespace

StatusOr<Stage2Result> FitStage2(const capture::Capture& capture, const stage1::Stage1Params& stage1,
                                 const Stage2Options& options, const Stage2Control& control) {
    Stage2Fit fit(capture, stage1, options, control);
    return fit.Run();
}

HeldOutMeans MeanHeldOut(const Stage2Result& result, bool novel_light) {
    HeldOutMeans m;
    for (const HeldOutFrame& h : result.heldout)
        if (h.novel_light == novel_light) {
            m.psnr_stage1_db += h.psnr_stage1_db;
            m.psnr_db += h.psnr_db;
            ++m.frames;
        }
    if (m.frames) {
        m.psnr_stage1_db /= m.frames;
        m.psnr_db /= m.frames;
    }
    return m;
}

std::string ResidualSectionJson(const Stage2Result& r) {
    const ResidualConfig& c = r.model.config();
    json metrics = {{"heldout_psnr_stage1_db", r.heldout_psnr_stage1_db},
                    {"heldout_psnr_db", r.heldout_psnr_db},
                    {"heldout_frames", r.heldout_frames},
                    {"passes", r.passes},
                    {"seconds", r.seconds}};
    // Held-out means split by what is new in the frame: the light (seen views) or the view.
    for (bool novel_light : {true, false}) {
        HeldOutMeans m = MeanHeldOut(r, novel_light);
        if (m.frames == 0) continue;
        std::string key = novel_light ? "novel_lights_psnr" : "novel_views_known_lights_psnr";
        metrics[key + "_stage1_db"] = m.psnr_stage1_db;
        metrics[key + "_db"] = m.psnr_db;
    }
    json frames = json::array();  // per held-out frame, to see where the residual gains or loses
    for (const HeldOutFrame& h : r.heldout)
        frames.push_back({{"frame", h.frame},
                          {"novel_light", h.novel_light},
                          {"psnr_stage1_db", h.psnr_stage1_db},
                          {"psnr_db", h.psnr_db}});
    metrics["frames"] = frames;
    json solve = {{"what", "the chosen model's CGLS solve: ||A x - b||^2 per row, training and held-back frames"},
                  {"iterations", json::array()},
                  {"train_loss", json::array()},
                  {"heldout_loss", json::array()}};
    for (const SolveStep& step : r.final_history) {
        solve["iterations"].push_back(step.iteration);
        solve["train_loss"].push_back(step.train_loss);
        solve["heldout_loss"].push_back(step.heldout_loss);
    }
    metrics["solve_history"] = solve;
    json selection = json::array();
    for (const Candidate& cand : r.candidates) selection.push_back(CandidateJson(cand));
    if (r.dropped) {
        // The record of the search stays; no model, so readers render stage 1 alone.
        return json{{"reason",
                     StrCat("the chosen model (", c.ToString(),
                            ") gained under the minimum over no residual on the held-back frames")},
                    {"metrics", metrics},
                    {"selection", selection}}
            .dump();
    }
    return json{{"kind", "dual-level spherical harmonics on Gaussians along strands"},
                {"view_degree", c.view_degree},
                {"light_degree", c.light_degree},
                {"anchors", c.anchors},
                {"strand_fraction", c.strand_fraction},
                {"segments", c.segments},
                {"seed", c.seed},
                {"ridge", r.ridge},
                {"carrying_strands", r.model.num_strands()},
                {"coefficients", r.model.coeffs().size()},
                {"paper_coefficients", r.paper_coefficients},
                {"metrics", metrics},
                {"selection", selection}}
        .dump();
}

}  // namespace groomlight::stage2
