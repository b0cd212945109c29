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
    Vector b;           ///< target: observed - exposure x stage 1 (or observed for whole_image)
    Vector stage1;      ///< exposure x stage-1 render at the rows (zero for whole_image)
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
std::vector<double> FrameMse(const ResidualOperator& op, const FrameSet& set, const Vector* y) {
    std::vector<double> mse(set.frames.size(), 0.0);
    for (size_t n = 0; n < set.frames.size(); ++n) {
        size_t r0 = op.row_offset(n), r1 = op.row_offset(n + 1);
        double e = 0;
        for (size_t r = r0; r < r1; ++r) {
            double predicted = y ? std::max(0.0, set.stage1[r] + (*y)[r]) : set.stage1[r];
            double d = predicted - (set.b[r] + set.stage1[r]);
            e += d * d;
        }
        mse[n] = e / double(std::max<size_t>(1, r1 - r0));
    }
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
    return {{"view_degree", c.config.view_degree}, {"light_degree", c.config.light_degree}, {"anchors", c.config.anchors},
            {"strand_fraction", c.config.strand_fraction}, {"ridge", c.ridge}, {"coefficients", c.coefficients},
            {"validation_psnr_db", c.validation_psnr_db}, {"validation_gain_db", c.validation_gain_db},
            {"iterations", c.iterations},
            {"best_iteration", c.best_iteration}, {"seconds", c.seconds}};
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
    } catch (const json::exception& e) {
        return absl::InvalidArgumentError(StrCat(path.string(), ": ", e.what()));
    }
    return out;
}

}  // namespace

StatusOr<Stage2Result> FitStage2(const capture::Capture& capture, const stage1::Stage1Params& stage1,
                                 const Stage2Options& o, const Stage2Control& control) {
    auto start = std::chrono::steady_clock::now();
    auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
    auto log = GetLogger("core.stage2");
    auto cancelled = [&] { return control.cancel && control.cancel->load(); };
    auto report = [&](const std::string& phase, int step, int total, double loss, double psnr) {
        if (!control.progress) return;
        Stage2Progress p;
        p.phase = phase;
        p.step = step;
        p.total = total;
        p.loss = loss;
        p.heldout_psnr_db = psnr;
        p.elapsed_s = elapsed();
        p.eta_s = step > 0 ? p.elapsed_s * double(total - step) / double(step) : 0;
        control.progress(p);
    };
    for (int d : o.view_degrees) if (d < 0 || d > 3) return absl::InvalidArgumentError("stage2: view degrees must be in 0..3");
    for (int d : o.light_degrees) if (d < 0 || d > 3) return absl::InvalidArgumentError("stage2: light degrees must be in 0..3");
    for (int k : o.anchor_counts) if (k < 1 || k > 64) return absl::InvalidArgumentError("stage2: anchor counts must be in 1..64");
    for (double f : o.strand_fractions)
        if (!(f > 0 && f <= 1)) return absl::InvalidArgumentError("stage2: strand fractions must be in (0, 1]");
    if (o.select && (o.view_degrees.empty() || o.light_degrees.empty() || o.anchor_counts.empty() || o.strand_fractions.empty()))
        return absl::InvalidArgumentError("stage2: model selection needs at least one value of every knob");

    // Everything read and checked before long work.
    GROOMLIGHT_ASSIGN_OR_RETURN(scene::FrameData data, scene::ReadFrames(capture));
    GROOMLIGHT_ASSIGN_OR_RETURN(scene::CaptureScene scene, scene::LoadCaptureScene(capture));
    GROOMLIGHT_RETURN_IF_ERROR(scene::CheckFitInputs(capture, scene.strands, data));
    GROOMLIGHT_ASSIGN_OR_RETURN(geometry::ScalpMap map, geometry::ScalpMap::Build(scene.strands, scene.head_or_null()));
    render::HairMaterial material = stage1.ToMaterial(map.MapPoints(scene.strands));

    // Roles: training frames solve; every n-th training light and every m-th training camera are
    // held back for stopping and selection; the capture's held-out frames (novel views, novel
    // lights) score the result.
    const scene::FrameSplit split(capture);
    const std::set<size_t>& train_lights = split.train_lights();
    const std::set<size_t>& train_cameras = split.train_cameras();
    if (train_lights.size() < 2) return absl::InvalidArgumentError("stage2: needs at least two training lights");
    std::set<size_t> validation_lights = scene::EveryNth(train_lights, o.validation_light_every);
    if (validation_lights.empty()) validation_lights.insert(*train_lights.rbegin());
    std::set<size_t> validation_cameras;
    if (o.validation_camera_every > 0 && train_cameras.size() >= 3)
        validation_cameras = scene::EveryNth(train_cameras, o.validation_camera_every);
    enum Role { kSolve, kValidate, kTest };
    FrameSet sets[3];
    std::vector<int> role(capture.frames.size(), -1);
    for (size_t i = 0; i < capture.frames.size(); ++i) {
        const capture::Frame& f = capture.frames[i];
        if (f.back_lit) continue;
        bool test = split.IsTest(i);
        bool held_back = validation_lights.count(f.light) || validation_cameras.count(f.camera);
        role[i] = test ? kTest : (held_back ? kValidate : kSolve);
    }

    // Stage-1 renders, one OLAT pass per camera and role (training at target_spp, held-out at
    // eval_spp); deterministic per camera. An OLAT pass shares its camera paths between lights,
    // so its noise is common to them: held-back frames get their own pass, or the solve's fit
    // of that noise would look like a gain on them.
    Stage2Result result;
    result.whole_image = o.whole_image;
    std::vector<capture::Image> stage1_images(capture.frames.size());
    {
        int total = 0, done = 0;
        std::vector<std::vector<size_t>> groups;  // frame indices sharing a camera and role
        for (size_t c = 0; c < capture.cameras.size(); ++c) {
            for (int r : {kSolve, kValidate, kTest}) {
                std::vector<size_t> g;
                for (size_t i = 0; i < capture.frames.size(); ++i)
                    if (role[i] == r && capture.frames[i].camera == c && !(o.whole_image && r != kTest)) g.push_back(i);
                if (!g.empty()) groups.push_back(g);
            }
        }
        total = int(groups.size());
        for (const auto& g : groups) {
            if (cancelled()) return absl::CancelledError("stage 2 cancelled while rendering targets");
            const capture::Frame& f0 = capture.frames[g[0]];
            bool test = role[g[0]] == kTest;
            std::vector<capture::PointLight> lights;
            for (size_t i : g) {
                capture::PointLight l = capture.lights[capture.frames[i].light];
                for (int k = 0; k < 3; ++k) l.intensity[size_t(k)] *= stage1.Gain(capture.frames[i].light, k);
                lights.push_back(l);
            }
            render::RenderSettings rs;
            rs.spp = test ? o.eval_spp : o.target_spp;
            rs.max_bounces = o.bounces;
            rs.rr_depth = o.rr_depth;
            rs.seed = HashCombine(o.seed, HashCombine(f0.camera, test ? 2 : role[g[0]] == kValidate ? 3 : 1));
            GROOMLIGHT_ASSIGN_OR_RETURN(auto images, render::RenderOlat(*scene.scene, material, capture.cameras[f0.camera], lights, rs));
            for (size_t k = 0; k < g.size(); ++k) stage1_images[g[k]] = std::move(images[k]);
            report("targets", ++done, total, 0, 0);
        }
        result.target_seconds = elapsed();
    }
    // Rows and targets.
    for (size_t i = 0; i < capture.frames.size(); ++i) {
        if (role[i] < 0) continue;
        const capture::Frame& f = capture.frames[i];
        FrameSet& s = sets[role[i]];
        ResidualFrame rf;
        rf.camera = f.camera;
        rf.light = capture.lights[f.light];
        for (int k = 0; k < 3; ++k) rf.light.intensity[size_t(k)] *= stage1.Gain(f.light, k);
        rf.exposure = f.exposure;
        const capture::Image& mask = data.masks[i];
        const capture::Image& obs = data.images[i];
        const capture::Image* s1 = stage1_images[i].pixels.empty() ? nullptr : &stage1_images[i];
        for (int y = 0; y < mask.height; ++y) {
            for (int x = 0; x < mask.width; ++x) {
                if (mask.at(x, y, 0) <= 0.5f) continue;
                rf.pixels.push_back(uint32_t(y) * uint32_t(mask.width) + uint32_t(x));
                for (int c = 0; c < 3; ++c) {
                    double pbr = s1 ? f.exposure * double(s1->at(x, y, c)) : 0.0;
                    double t = double(obs.at(x, y, c)) - pbr;
                    if (!std::isfinite(t)) return absl::InvalidArgumentError(StrCat("/frames/", i, "/image: non-finite pixel at ", x, ",", y));
                    s.b.push_back(t);
                    s.stage1.push_back(pbr);
                }
            }
        }
        s.capture_frames.push_back(i);
        s.lights.push_back(f.light);
        s.frames.push_back(std::move(rf));
    }
    if (sets[kSolve].frames.empty()) return absl::InvalidArgumentError("stage2: no training frames");
    stage1_images.clear();

    // Candidate solves.
    std::map<double, std::unique_ptr<SplatSetup>> setups;
    auto setup_for = [&](double fraction) -> const SplatSetup& {
        auto& slot = setups[fraction];
        if (!slot) {
            slot = std::make_unique<SplatSetup>();
            ResidualConfig c = o.model;
            c.strand_fraction = fraction;
            slot->gaussians = splat::BuildStrandGaussians(scene.strands, capture.hair.radius, c.gaussian_options());
            slot->cameras = BuildSplatCameras(slot->gaussians, capture.cameras);
            if (o.shadowed) {
                slot->visibility.resize(capture.lights.size());
                for (const FrameSet& fs : sets)
                    for (size_t l : fs.lights)
                        if (!slot->visibility[l])
                            slot->visibility[l] = std::make_shared<const std::vector<float>>(
                                PointLightVisibility(*scene.scene, slot->gaussians, capture.lights[l].position));
            }
        }
        return *slot;
    };
    size_t groom_strands = scene.strands.num_strands();
    int planned = 1, evaluated = 0;
    // A solve's coefficients and per-iteration record, kept while its candidate may be picked.
    struct Solved {
        Vector x;
        std::vector<SolveStep> history;
    };
    auto solve = [&](const ResidualConfig& config, double ridge, Candidate& cand, Solved* out, bool final_solve) -> Status {
        auto t0 = std::chrono::steady_clock::now();
        const SplatSetup& su = setup_for(config.strand_fraction);
        ResidualOperator A(config, su.gaussians, su.cameras, su.Frames(sets[kSolve]));
        ResidualOperator V(config, su.gaussians, su.cameras, su.Frames(sets[kValidate]));
        LeastSquaresProblem p;
        p.rows = A.rows();
        p.cols = A.cols();
        p.b = &sets[kSolve].b;
        p.apply = [&](const Vector& x, Vector& y) { A.Apply(x, y); };
        p.adjoint = [&](const Vector& y, Vector& x) { A.ApplyAdjoint(y, x); };
        // Block-Jacobi where the blocks fit the budget, Jacobi otherwise.
        if (A.cols() * A.block_size() <= o.block_preconditioner_limit) {
            p.block = A.block_size();
            p.blocks = A.ApproxBlockDiagonal();
            p.diagonal.resize(p.cols);
            for (size_t q = 0; q < p.cols; ++q) p.diagonal[q] = p.blocks[q * p.block + q % p.block];
        } else {
            p.diagonal = A.ApproxDiagonal();
        }
        double mean = 0;
        size_t seen = 0;
        for (double d : p.diagonal) if (d > 0) { mean += d; ++seen; }
        mean = seen ? mean / double(seen) : 1.0;
        // Sobolev ridge: heavier on high view and light bands.
        p.ridge.resize(p.cols);
        const int nv = config.nv(), nl = config.nl();
        for (size_t q = 0; q < p.cols; ++q) {
            int jv = int((q / size_t(nl)) % size_t(nv)), jl = int(q % size_t(nl));
            int lv = splat::ShBand(jv), ll = splat::ShBand(jl);
            p.ridge[q] = ridge * mean * (1 + lv * (lv + 1) + ll * (ll + 1));
        }
        Vector yv;
        SolveControl sc;
        sc.max_iterations = o.max_iterations;
        sc.patience = o.patience;
        sc.cancel = control.cancel;
        // Stopping and selection score the held-back frames as the held-out ones are scored.
        sc.validate = [&](const Vector& x) {
            V.Apply(x, yv);
            return GeometricMeanMse(FrameMse(V, sets[kValidate], &yv));
        };
        sc.progress = [&](int it, double train, double held) {
            report(final_solve ? "solve" : "select", evaluated, planned, train, PsnrOfMse(held));
            (void)it;
        };
        SolveResult r = o.solver == Solver::kCgls ? SolveCgls(p, sc) : SolveAdam(p, sc, AdamOptions{});
        if (r.cancelled) return absl::CancelledError("stage 2 cancelled");
        for (double v : r.x)
            if (!std::isfinite(v)) return absl::InternalError(StrCat("stage 2: non-finite coefficients in ", config.ToString()));
        result.passes += r.iterations;
        cand.config = config;
        cand.ridge = ridge;
        cand.coefficients = p.cols;
        cand.validation_psnr_db = PsnrOfMse(r.heldout_loss);
        cand.validation_gain_db = r.history.empty() ? 0.0 : cand.validation_psnr_db - PsnrOfMse(r.history.front().heldout_loss);
        cand.iterations = r.iterations;
        cand.best_iteration = r.best_iteration;
        cand.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (out) {
            out->x = std::move(r.x);
            out->history = std::move(r.history);
        }
        return Status();
    };

    std::vector<Candidate> done;
    if (control.resume && !o.checkpoint.empty() && fs::exists(o.checkpoint)) {
        GROOMLIGHT_ASSIGN_OR_RETURN(done, ReadCheckpoint(o.checkpoint, o.model));
        log->info("stage 2: resuming with {} candidates done", done.size());
    }
    double ridge = o.ridge;
    // Solves of this run by candidate index: the chosen one's is the result, so it is not
    // solved again (a candidate done before a resume is: solves are deterministic).
    std::map<size_t, Solved> kept;
    // At the current ridge and within the tolerance of the best candidate at it.
    auto within_of_best = [&](const Candidate& c) {
        double best = -1e30;
        for (const Candidate& d : done) if (d.ridge == ridge) best = std::max(best, d.validation_psnr_db);
        return c.ridge == ridge && c.validation_psnr_db >= best - o.tolerance_db;
    };
    auto evaluate = [&](const ResidualConfig& config) -> StatusOr<const Candidate*> {
        for (const Candidate& c : done) if (SameCandidate(c, config, ridge)) return &c;
        Candidate cand;
        Solved solved;
        GROOMLIGHT_RETURN_IF_ERROR(solve(config, ridge, cand, &solved, false));
        kept[done.size()] = std::move(solved);
        ++evaluated;
        log->info("stage 2: {} ridge {} -> {:.2f} dB held-back, {} coefficients, {} iterations", config.ToString(), ridge,
                  cand.validation_psnr_db, cand.coefficients, cand.iterations);
        done.push_back(cand);
        // A candidate out of the tolerance of the best at its ridge is never picked.
        for (auto it = kept.begin(); it != kept.end();)
            it = done[it->first].ridge != ridge || within_of_best(done[it->first]) ? std::next(it) : kept.erase(it);
        if (!o.checkpoint.empty()) GROOMLIGHT_RETURN_IF_ERROR(WriteCheckpoint(o.checkpoint, done));
        return &done.back();
    };

    ResidualConfig chosen = o.model;
    if (o.select) {
        // Coordinate descent from the largest model on the smallest strand fraction: the view
        // degree lowered to the smallest value within the tolerance of the best so far, then the
        // light degree at that view degree, then k; the ridge on the model reached; then more
        // strands. Each step's candidates are cheaper than the last's (the degrees multiply the
        // cost of a pass), and no candidate carries both the largest degrees and every strand.
        ResidualConfig top = o.model;
        top.view_degree = *std::max_element(o.view_degrees.begin(), o.view_degrees.end());
        top.light_degree = *std::max_element(o.light_degrees.begin(), o.light_degrees.end());
        top.anchors = *std::max_element(o.anchor_counts.begin(), o.anchor_counts.end());
        top.strand_fraction = *std::min_element(o.strand_fractions.begin(), o.strand_fractions.end());
        std::vector<double> larger;
        for (double f : o.strand_fractions) if (f != top.strand_fraction) larger.push_back(f);
        std::sort(larger.begin(), larger.end());
        planned = int(o.view_degrees.size() + o.light_degrees.size() + o.anchor_counts.size()) - 2 +
                  int(o.ridges.size()) - 1 + int(larger.size());  // at most
        GROOMLIGHT_RETURN_IF_ERROR(evaluate(top).status());
        ResidualConfig current = top;
        // Lowers one knob: every value of it at `current`, then the smallest within the tolerance.
        auto descend = [&](const std::vector<int>& values, int ResidualConfig::*knob) -> Status {
            std::vector<int> sorted = values;
            std::sort(sorted.begin(), sorted.end());
            for (int v : sorted) {
                if (cancelled()) return absl::CancelledError("stage 2 cancelled");
                ResidualConfig c = current;
                c.*knob = v;
                GROOMLIGHT_RETURN_IF_ERROR(evaluate(c).status());
            }
            for (int v : sorted) {
                ResidualConfig c = current;
                c.*knob = v;
                for (const Candidate& d : done)
                    if (SameCandidate(d, c, ridge) && within_of_best(d)) { current = c; return Status(); }
            }
            return Status();
        };
        GROOMLIGHT_RETURN_IF_ERROR(descend(o.view_degrees, &ResidualConfig::view_degree));
        GROOMLIGHT_RETURN_IF_ERROR(descend(o.light_degrees, &ResidualConfig::light_degree));
        GROOMLIGHT_RETURN_IF_ERROR(descend(o.anchor_counts, &ResidualConfig::anchors));
        // The ridge, on the model reached: the strongest within the tolerance of the best on the
        // held-back frames (a stronger ridge is a smaller model, as a lower degree is) is that of
        // every later candidate, and only candidates at it are picked.
        if (!o.ridges.empty()) {
            std::vector<std::pair<double, double>> scores;  // (ridge, held-back PSNR)
            for (const Candidate& d : done) if (SameCandidate(d, current, ridge)) scores.push_back({ridge, d.validation_psnr_db});
            const double descent_ridge = ridge;
            for (double r : o.ridges) {
                if (cancelled()) return absl::CancelledError("stage 2 cancelled");
                if (r == descent_ridge) continue;
                ridge = r;
                GROOMLIGHT_ASSIGN_OR_RETURN(const Candidate* cand, evaluate(current));
                scores.push_back({r, cand->validation_psnr_db});
            }
            double best_db = -1e30;
            for (const auto& [r, db] : scores) best_db = std::max(best_db, db);
            ridge = -1;
            for (const auto& [r, db] : scores) if (db >= best_db - o.tolerance_db) ridge = std::max(ridge, r);
            for (auto it = kept.begin(); it != kept.end();)  // solves at the ridges not kept
                it = within_of_best(done[it->first]) ? std::next(it) : kept.erase(it);
        }
        // More strands while a step gains at least the tolerance: a step that gains less makes
        // the smaller fraction the pick, and the gains shrink with the fraction (on `demo`,
        // 0.25 -> 0.5 gained 0.05 dB and 0.5 -> 1.0 lost 0.01 dB, at twice the time each).
        double previous_db = -1e30;
        for (const Candidate& d : done) if (SameCandidate(d, current, ridge)) previous_db = d.validation_psnr_db;
        for (double f : larger) {
            if (cancelled()) return absl::CancelledError("stage 2 cancelled");
            ResidualConfig c = current;
            c.strand_fraction = f;
            GROOMLIGHT_ASSIGN_OR_RETURN(const Candidate* cand, evaluate(c));
            if (cand->validation_psnr_db < previous_db + o.tolerance_db) break;
            previous_db = cand->validation_psnr_db;
        }
        // The smallest evaluated model within the tolerance of the best.
        const Candidate* pick = nullptr;
        for (const Candidate& c : done)
            if (within_of_best(c) && (!pick || c.coefficients < pick->coefficients)) pick = &c;
        chosen = pick->config;
    }
    // The chosen model's coefficients: its solve in this run, or one more (deterministic) solve.
    Candidate final_cand;
    Solved final_solve;
    size_t chosen_index = done.size();
    for (size_t i = 0; i < done.size(); ++i) if (SameCandidate(done[i], chosen, ridge)) chosen_index = i;
    if (kept.count(chosen_index)) {
        final_cand = done[chosen_index];
        final_solve = std::move(kept[chosen_index]);
    } else {
        GROOMLIGHT_RETURN_IF_ERROR(solve(chosen, ridge, final_cand, &final_solve, true));
    }
    kept.clear();
    Vector coeffs = std::move(final_solve.x);
    result.final_history = std::move(final_solve.history);
    if (!o.select) done.push_back(final_cand);
    result.candidates = done;
    for (size_t i = 0; i < done.size(); ++i) if (SameCandidate(done[i], chosen, ridge)) result.chosen = i;
    result.ridge = ridge;
    const SplatSetup& su = setup_for(chosen.strand_fraction);
    result.model = ResidualModel(chosen, su.gaussians.num_strands());
    // Model no more than the scene needs: a residual that does not beat none on frames it was
    // not solved on is noise fitted, not appearance.
    result.dropped = final_cand.validation_gain_db < o.min_gain_db;
    if (result.dropped) {
        log->info("stage 2: {} gains {:.3f} dB over no residual on the held-back frames (< {} dB): dropped",
                  chosen.ToString(), final_cand.validation_gain_db, o.min_gain_db);
        std::fill(coeffs.begin(), coeffs.end(), 0.0);
    }
    result.model.coeffs() = std::move(coeffs);
    result.paper_coefficients = PaperCoefficients(groom_strands);

    // Held-out score: per frame PSNR in the mask, stage 1 alone and with the residual.
    const FrameSet& test = sets[kTest];
    if (!test.frames.empty()) {
        report("evaluate", 0, 1, 0, 0);
        ResidualOperator T(chosen, su.gaussians, su.cameras, su.Frames(test));
        Vector yt;
        T.Apply(result.model.coeffs(), yt);
        std::vector<double> mse1 = FrameMse(T, test, nullptr), mse2 = FrameMse(T, test, &yt);
        double sum1 = 0, sum2 = 0;
        for (size_t n = 0; n < test.frames.size(); ++n) {
            HeldOutFrame h;
            h.frame = test.capture_frames[n];
            h.novel_light = split.IsNovelLight(h.frame);
            h.psnr_stage1_db = PsnrOfMse(mse1[n]);
            h.psnr_db = PsnrOfMse(mse2[n]);
            result.heldout.push_back(h);
            sum1 += h.psnr_stage1_db;
            sum2 += h.psnr_db;
        }
        result.heldout_frames = test.frames.size();
        result.heldout_psnr_stage1_db = sum1 / double(test.frames.size());
        result.heldout_psnr_db = sum2 / double(test.frames.size());
        report("evaluate", 1, 1, 0, result.heldout_psnr_db);
    }
    result.seconds = elapsed();
    log->info("stage 2: chose {} ({} coefficients; the paper's configuration: {}), held-out {:.2f} -> {:.2f} dB",
              chosen.ToString(), result.model.coeffs().size(), result.paper_coefficients,
              result.heldout_psnr_stage1_db, result.heldout_psnr_db);
    return result;
}

HeldOutMeans MeanHeldOut(const Stage2Result& result, bool novel_light) {
    HeldOutMeans m;
    for (const HeldOutFrame& h : result.heldout)
        if (h.novel_light == novel_light) { m.psnr_stage1_db += h.psnr_stage1_db; m.psnr_db += h.psnr_db; ++m.frames; }
    if (m.frames) { m.psnr_stage1_db /= m.frames; m.psnr_db /= m.frames; }
    return m;
}

Status WriteStage2Assets(const fs::path& dir, const Stage2Result& r) {
    if (!fs::exists(dir / "appearance.json"))
        return absl::FailedPreconditionError(StrCat("'", dir.string(), "' has no appearance.json: write stage 1 first"));
    if (r.dropped) {
        std::error_code ec;
        fs::remove(dir / "residual.bin", ec);  // from an earlier fit into the same bundle
    } else {
        GROOMLIGHT_RETURN_IF_ERROR(WriteResidual(dir / "residual.bin", r.model));
    }
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(dir / "appearance.json"));
    json doc = json::parse(bytes.begin(), bytes.end(), nullptr, false);
    if (!doc.is_object()) return absl::InvalidArgumentError(StrCat((dir / "appearance.json").string(), ": not a JSON object"));
    const ResidualConfig& c = r.model.config();
    json metrics = {{"heldout_psnr_stage1_db", r.heldout_psnr_stage1_db}, {"heldout_psnr_db", r.heldout_psnr_db},
                    {"heldout_frames", r.heldout_frames}, {"passes", r.passes}, {"seconds", r.seconds}};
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
        frames.push_back({{"frame", h.frame}, {"novel_light", h.novel_light}, {"psnr_stage1_db", h.psnr_stage1_db}, {"psnr_db", h.psnr_db}});
    metrics["frames"] = frames;
    json selection = json::array();
    for (const Candidate& cand : r.candidates) selection.push_back(CandidateJson(cand));
    if (r.dropped) {
        // The record of the search stays; no file, so readers render stage 1 alone.
        doc["residual"] = {{"dropped", true},
                           {"reason", StrCat("the chosen model (", c.ToString(), ") gained under the minimum over no residual on the held-back frames")},
                           {"metrics", metrics}, {"selection", selection}};
    } else {
        doc["residual"] = {{"file", "residual.bin"},
                           {"kind", "dual-level spherical harmonics on Gaussians along strands"},
                           {"view_degree", c.view_degree}, {"light_degree", c.light_degree}, {"anchors", c.anchors},
                           {"strand_fraction", c.strand_fraction}, {"segments", c.segments}, {"seed", c.seed},
                           {"ridge", r.ridge}, {"whole_image", r.whole_image},
                           {"carrying_strands", r.model.num_strands()}, {"coefficients", r.model.coeffs().size()},
                           {"paper_coefficients", r.paper_coefficients},
                           {"metrics", metrics},
                           {"selection", selection}};
    }
    std::string text = doc.dump(2);
    return WriteFileBytesAtomically(dir / "appearance.json", text.data(), text.size());
}

StatusOr<Stage2Assets> ReadStage2Assets(const fs::path& dir) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(dir / "appearance.json"));
    json doc = json::parse(bytes.begin(), bytes.end(), nullptr, false);
    if (!doc.is_object()) return absl::InvalidArgumentError(StrCat((dir / "appearance.json").string(), ": not a JSON object"));
    if (!doc.contains("residual")) return absl::NotFoundError(StrCat((dir / "appearance.json").string(), ": no residual (stage 2 not fitted)"));
    if (doc["residual"].value("dropped", false))
        return absl::NotFoundError(StrCat((dir / "appearance.json").string(), ": the fit dropped the residual (", doc["residual"].value("reason", ""), ")"));
    std::string file = doc["residual"].value("file", "residual.bin");
    if (file.find('/') != std::string::npos || file.find("..") != std::string::npos)
        return absl::InvalidArgumentError(StrCat((dir / "appearance.json").string(), ": /residual/file must be a file name in the bundle"));
    Stage2Assets a;
    GROOMLIGHT_ASSIGN_OR_RETURN(a.model, ReadResidual(dir / file));
    a.whole_image = doc["residual"].value("whole_image", false);
    return a;
}

}  // namespace groomlight::stage2
