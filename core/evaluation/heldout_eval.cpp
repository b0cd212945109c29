#include "core/evaluation/heldout_eval.h"

#include <chrono>
#include <cmath>

#include <nlohmann/json.hpp>

#include "core/base/rng.h"
#include "core/base/strings.h"
#include "core/evaluation/fitted_bundle.h"
#include "core/parallel/communicator.h"
#include "core/scene/frame_split.h"

namespace groomlight::evaluation {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json Finite(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json ScoresJson(const metrics::DisplayScores& s) {
    return {{"psnr_db", Finite(s.psnr_db)}, {"ssim", Finite(s.ssim)}, {"flip", Finite(s.flip)}};
}

json MeansJson(const ScoreMeans& m) {
    json j = {{"frames", m.frames},
              {"score", ScoresJson(m.score)},
              {"linear_psnr_db", Finite(m.linear_psnr_db)},
              {"prediction_floor", ScoresJson(m.prediction_floor)}};
    if (m.truth_frames > 0) j["truth_floor"] = ScoresJson(m.truth_floor);
    return j;
}

capture::Image MeanImage(const capture::Image& a, const capture::Image& b) {
    capture::Image m = a;
    for (size_t i = 0; i < m.pixels.size(); ++i) m.pixels[i] = 0.5f * (a.pixels[i] + b.pixels[i]);
    return m;
}

}  // namespace

StatusOr<Split> ParseSplit(const std::string& name) {
    if (name == "test") return Split::kTest;
    if (name == "train") return Split::kTrain;
    if (name == "all") return Split::kAll;
    return absl::InvalidArgumentError(StrCat("--split '", name, "': expected test, train or all"));
}

ScoreMeans MeanScores(const std::vector<FrameEval>& frames, const std::function<bool(const FrameEval&)>& keep) {
    ScoreMeans m;
    int pred_psnr = 0, truth_psnr = 0;
    for (const FrameEval& f : frames) {
        if (!keep(f)) continue;
        ++m.frames;
        m.score.psnr_db += f.score.psnr_db;
        m.score.ssim += f.score.ssim;
        m.score.flip += f.score.flip;
        m.linear_psnr_db += f.linear_psnr_db;
        if (std::isfinite(f.prediction_floor.psnr_db)) {
            m.prediction_floor.psnr_db += f.prediction_floor.psnr_db;
            ++pred_psnr;
        }
        m.prediction_floor.ssim += f.prediction_floor.ssim;
        m.prediction_floor.flip += f.prediction_floor.flip;
        if (f.truth_floor) {
            ++m.truth_frames;
            if (std::isfinite(f.truth_floor->psnr_db)) {
                m.truth_floor.psnr_db += f.truth_floor->psnr_db;
                ++truth_psnr;
            }
            m.truth_floor.ssim += f.truth_floor->ssim;
            m.truth_floor.flip += f.truth_floor->flip;
        }
    }
    auto div = [](double& v, int n) { v = n > 0 ? v / n : std::numeric_limits<double>::infinity(); };
    if (m.frames > 0) {
        div(m.score.psnr_db, m.frames);
        div(m.score.ssim, m.frames);
        div(m.score.flip, m.frames);
        div(m.linear_psnr_db, m.frames);
        div(m.prediction_floor.psnr_db, pred_psnr);
        div(m.prediction_floor.ssim, m.frames);
        div(m.prediction_floor.flip, m.frames);
    }
    if (m.truth_frames > 0) {
        div(m.truth_floor.psnr_db, truth_psnr);
        div(m.truth_floor.ssim, m.truth_frames);
        div(m.truth_floor.flip, m.truth_frames);
    }
    return m;
}

namespace {

// A frame's identity in the report (its scores come later).
FrameEval DescribeFrame(const capture::Capture& cap, const scene::FrameSplit& split, size_t frame) {
    const capture::Frame& f = cap.frames[frame];
    FrameEval e;
    e.frame = frame;
    e.camera = cap.cameras[f.camera].id;
    e.light = cap.lights[f.light].id;
    e.novel_view = split.IsNovelView(frame);
    e.novel_light = split.IsNovelLight(frame);
    e.back_lit = f.back_lit;
    return e;
}

}  // namespace

std::vector<size_t> ScoredFrames(const capture::Capture& cap, const EvalOptions& o) {
    const scene::FrameSplit split(cap);
    std::vector<size_t> scored;
    for (size_t i = 0; i < cap.frames.size(); ++i) {
        bool in_split = o.split == Split::kAll || (o.split == Split::kTest) == split.IsTest(i);
        if (in_split && (!split.IsBackLit(i) || o.include_back_lit)) scored.push_back(i);
    }
    return scored;
}

namespace {

// What scoring one camera's frames needs.
struct CameraScoring {
    const FittedBundle& bundle;
    const scene::CaptureGroom& groom;
    const scene::FrameSplit& split;
    const EvalOptions& o;
    const FrameImagesSink& images;
    int bounces = 0;
};

// The frames of camera `c`: two renders each (their mean is the prediction, their difference the
// floor), scored against the capture's images and, where the truth folder has them, the truth's
// floor.
Status ScoreCamera(const CameraScoring& in, size_t c, const std::vector<size_t>& frames, EvalReport& report) {
    const capture::Capture& cap = in.groom.capture;
    render::RenderSettings rs;
    rs.spp = in.o.spp;
    rs.max_bounces = in.bounces;
    rs.rr_depth = in.o.rr_depth;
    rs.seed = HashCombine(in.o.seed, HashCombine(c, 1));
    render::RenderStats stats_a, stats_b;
    GROOMLIGHT_ASSIGN_OR_RETURN(auto first, RenderBundleFrames(in.bundle, in.groom, frames, rs, &stats_a));
    rs.seed = HashCombine(in.o.seed, HashCombine(c, 2));
    GROOMLIGHT_ASSIGN_OR_RETURN(auto second, RenderBundleFrames(in.bundle, in.groom, frames, rs, &stats_b));
    report.non_finite += stats_a.nonfinite_samples + stats_b.nonfinite_samples;
    for (size_t k = 0; k < frames.size(); ++k) {
        const capture::Frame& f = cap.frames[frames[k]];
        FrameEval e = DescribeFrame(cap, in.split, frames[k]);
        GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image observed, capture::ReadFrameImage(cap, frames[k]));
        GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image mask, capture::ReadFrameMask(cap, frames[k]));
        auto annotate = [&](const Status& s) { return Annotate(s, StrCat("frame ", frames[k], " (", f.image, ")")); };
        const capture::Image prediction = MeanImage(first[k], second[k]);
        auto score = metrics::CompareDisplay(observed, prediction, mask, &report.non_finite);
        if (!score.ok()) return annotate(score.status());
        e.score = *score;
        auto linear = metrics::CompareMasked(observed, prediction, mask);
        if (!linear.ok()) return annotate(linear.status());
        e.linear_psnr_db = linear->psnr_db;
        auto pred = metrics::CompareDisplay(first[k], second[k], mask, &report.non_finite);
        if (!pred.ok()) return annotate(pred.status());
        e.prediction_floor = *pred;
        const std::string name = fs::path(f.image).filename().string();
        const fs::path pa = cap.Resolve("truth/pair_a/" + name), pb = cap.Resolve("truth/pair_b/" + name);
        if (fs::exists(pa) && fs::exists(pb)) {
            GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image ta, capture::ReadImage(pa));
            GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image tb, capture::ReadImage(pb));
            auto truth = metrics::CompareDisplay(ta, tb, mask, &report.non_finite);
            if (!truth.ok()) return annotate(truth.status());
            e.truth_floor = *truth;
        }
        if (in.images) in.images(e, FrameImages{observed, prediction, mask});
        report.frames.push_back(e);
    }
    return Status();
}

// With several ranks, each scored some cameras: every rank ends with every frame's scores, in
// `order` (camera after camera, as one rank reports them). Each value has one rank that wrote it and zeros elsewhere, so the sum is exact.
void ShareScores(const parallel::Communicator& comm, const capture::Capture& cap, const scene::FrameSplit& split,
                 const std::vector<size_t>& order, EvalReport& report) {
    constexpr size_t kValues = 12;
    std::vector<double> v(kValues * order.size() + 1, 0.0);
    std::vector<size_t> slot(cap.frames.size(), 0);
    for (size_t k = 0; k < order.size(); ++k) slot[order[k]] = k;
    for (const FrameEval& e : report.frames) {
        double* x = &v[kValues * slot[e.frame]];
        const metrics::DisplayScores t = e.truth_floor.value_or(metrics::DisplayScores{});
        const double values[kValues] = {1,
                                        e.score.psnr_db,
                                        e.score.ssim,
                                        e.score.flip,
                                        e.linear_psnr_db,
                                        e.prediction_floor.psnr_db,
                                        e.prediction_floor.ssim,
                                        e.prediction_floor.flip,
                                        e.truth_floor ? 1.0 : 0.0,
                                        t.psnr_db,
                                        t.ssim,
                                        t.flip};
        std::copy(values, values + kValues, x);
    }
    v.back() = double(report.non_finite);
    comm.SumInPlace(v);
    report.frames.clear();
    for (size_t k = 0; k < order.size(); ++k) {
        const double* x = &v[kValues * k];
        FrameEval e = DescribeFrame(cap, split, order[k]);
        e.score = {x[1], x[2], x[3]};
        e.linear_psnr_db = x[4];
        e.prediction_floor = {x[5], x[6], x[7]};
        if (x[8] > 0) e.truth_floor = metrics::DisplayScores{x[9], x[10], x[11]};
        report.frames.push_back(e);
    }
    report.non_finite = size_t(v.back());
}

}  // namespace

StatusOr<EvalReport> EvaluateBundle(const fs::path& capture_dir, const fs::path& bundle_dir, const EvalOptions& o,
                                    const FrameImagesSink& images) {
    const auto start = std::chrono::steady_clock::now();
    GROOMLIGHT_ASSIGN_OR_RETURN(scene::CaptureGroom groom, scene::LoadCaptureGroom(capture_dir));
    GROOMLIGHT_ASSIGN_OR_RETURN(FittedBundle bundle, LoadFittedBundle(bundle_dir, groom, o.with_residual));
    const capture::Capture& cap = groom.capture;
    EvalReport report;
    report.parameters = bundle.parameters;
    report.residual = bundle.residual.has_value();
    report.residual_only = bundle.residual_only;
    report.spp = o.spp;
    report.bounces = o.bounces > 0 ? o.bounces : bundle.bounces;

    // The scored frames, grouped by camera (one OLAT pass renders a camera's frames); with
    // several ranks, the cameras are dealt round-robin over them.
    const scene::FrameSplit split(cap);
    std::vector<std::vector<size_t>> by_camera(cap.cameras.size());
    const std::vector<size_t> scored = ScoredFrames(cap, o);
    for (size_t i : scored) by_camera[cap.frames[i].camera].push_back(i);
    if (scored.empty())
        return absl::InvalidArgumentError(StrCat("capture '", capture_dir.string(), "': no frames in the split"));
    const int rank = o.comm ? o.comm->rank() : 0, ranks = o.comm ? o.comm->size() : 1;
    const CameraScoring in{bundle, groom, split, o, images, report.bounces};
    int done = 0, total = 0, group = 0;
    for (const auto& g : by_camera) total += !g.empty();
    bool failed = false;
    Status status;
    for (size_t c = 0; c < by_camera.size() && !failed; ++c) {
        if (by_camera[c].empty() || group++ % ranks != rank) continue;
        status = ScoreCamera(in, c, by_camera[c], report);
        failed = !status.ok();
        if (o.progress) o.progress(++done, total);
    }
    if (ranks > 1) {
        if (o.comm->AnyFailed(failed)) return failed ? status : absl::AbortedError("eval: another rank failed");
        std::vector<size_t> order;
        for (const auto& g : by_camera) order.insert(order.end(), g.begin(), g.end());
        ShareScores(*o.comm, cap, split, order, report);
    } else if (failed) {
        return status;
    }
    report.all = MeanScores(report.frames, [](const FrameEval&) { return true; });
    report.novel_lights = MeanScores(report.frames, [](const FrameEval& f) { return f.novel_light; });
    report.novel_views_known_lights =
        MeanScores(report.frames, [](const FrameEval& f) { return f.novel_view && !f.novel_light; });
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return report;
}

std::string EvalReportJson(const EvalReport& r) {
    json frames = json::array();
    for (const FrameEval& f : r.frames) {
        json j = {{"frame", f.frame},
                  {"camera", f.camera},
                  {"light", f.light},
                  {"novel_view", f.novel_view},
                  {"novel_light", f.novel_light},
                  {"back_lit", f.back_lit},
                  {"score", ScoresJson(f.score)},
                  {"linear_psnr_db", Finite(f.linear_psnr_db)},
                  {"prediction_floor", ScoresJson(f.prediction_floor)}};
        if (f.truth_floor) j["truth_floor"] = ScoresJson(*f.truth_floor);
        frames.push_back(j);
    }
    json doc = {
        {"format", "groomlight.eval/1"},
        {"metrics",
         "PSNR (peak 1), SSIM (Wang 2004), FLIP (LDR) on exposed, [0,1]-clamped, sRGB-encoded images in the hair mask"},
        {"parameters", r.parameters},
        {"residual", r.residual},
        {"residual_only", r.residual_only},
        {"spp", r.spp},
        {"bounces", r.bounces},
        {"non_finite", r.non_finite},
        {"seconds", r.seconds},
        {"mean", MeansJson(r.all)},
        {"novel_lights", MeansJson(r.novel_lights)},
        {"novel_views_known_lights", MeansJson(r.novel_views_known_lights)},
        {"frames", frames}};
    return doc.dump(2);
}

}  // namespace groomlight::evaluation
