#include "core/pipeline/fit_estimate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "core/base/strings.h"
#include "core/geometry/head_mesh.h"
#include "core/scene/capture_scene.h"
#include "core/scene/frame_split.h"
#include "core/splat/rasterizer.h"
#include "core/splat/sh.h"
#include "core/stage1/path_cache.h"

namespace groomlight::pipeline {
namespace {

// Seconds of one core per counted unit: per path vertex traced (the extension ray, shading and
// the next direction), per light at a vertex (its shadow ray and BSDF), per cached vertex and
// image of a loss evaluation (dual numbers), per compositing entry and frame of a stage-2 pass,
// and per coefficient of a pass. The counts are the bounds above, not the vertices a fit finds,
// so these are per counted unit: calibrated on tiny, small and pbrt_lite with the default
// configuration on the 2-core build machine so that the estimate is above the measured core
// time on each: 2.6 to 12 times it, the densest capture (small) closest (bench_fit_estimate).
constexpr double kSecondsPerVertex = 0.7e-6;
constexpr double kSecondsPerLightAtVertex = 0.175e-6;
constexpr double kSecondsPerLossVertex = 0.04e-6;
constexpr double kSecondsPerSplatEntry = 1e-11;
constexpr double kSecondsPerCoefficient = 1e-11;
// Resident memory of a fit process before it reads anything (the program and its libraries).
constexpr double kProgramBytes = 160.0 * (1 << 20);

// Pixels of `cam` inside the projection of the box [lo, hi]: the hull of its eight corners is
// the projection's bounding rectangle for a pinhole camera with every corner in front.
uint64_t CoveredPixels(const capture::Camera& cam, const Vec3d& lo, const Vec3d& hi) {
    const uint64_t all = uint64_t(cam.width) * uint64_t(cam.height);
    if (cam.has_distortion()) return all;
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (int k = 0; k < 8; ++k) {
        Vec3d p(k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z);
        if (!(cam.WorldToCamera(p).z > 1e-6)) return all;
        auto px = cam.Project(p);
        if (!px) return all;
        x0 = std::min(x0, px->x), x1 = std::max(x1, px->x);
        y0 = std::min(y0, px->y), y1 = std::max(y1, px->y);
    }
    auto span = [](double a, double b, int size) {
        double lo_px = std::max(0.0, std::floor(a)), hi_px = std::min(double(size), std::ceil(b) + 1);
        return uint64_t(std::max(0.0, hi_px - lo_px));
    };
    return span(x0, x1, cam.width) * span(y0, y1, cam.height);
}

// Per camera: which frames train, and how many lights they use.
struct CameraFrames {
    std::vector<size_t> train, test;
    std::set<size_t> train_lights;
};

std::vector<CameraFrames> FramesPerCamera(const capture::Capture& capture, bool use_back_lit) {
    const scene::FrameSplit split(capture);
    std::vector<CameraFrames> out(capture.cameras.size());
    for (size_t i = 0; i < capture.frames.size(); ++i) {
        const capture::Frame& f = capture.frames[i];
        if (split.IsTrain(i, use_back_lit)) {
            out[f.camera].train.push_back(i);
            out[f.camera].train_lights.insert(f.light);
        } else if (split.IsScoredTest(i)) {
            out[f.camera].test.push_back(i);
        }
    }
    return out;
}

// Every frame's image (up to four channels) and mask, as float.
double FrameBytes(const capture::Capture& capture) {
    double sum = 0;
    for (const capture::Frame& f : capture.frames) {
        const capture::Camera& c = capture.cameras[f.camera];
        sum += double(c.width) * c.height * (4 + 1) * sizeof(float);
    }
    return sum;
}

// Core-seconds of rendering `lights` lights of a camera at `spp` and `depth`.
double RenderSeconds(uint64_t covered, double spp, int depth, size_t lights) {
    return double(covered) * spp * depth * (kSecondsPerVertex + double(lights) * kSecondsPerLightAtVertex);
}

}  // namespace

StatusOr<SceneExtent> MeasureSceneExtent(const capture::Capture& capture) {
    SceneExtent e;
    GROOMLIGHT_ASSIGN_OR_RETURN(geometry::StrandSet strands, scene::LoadStrandsInMeters(capture));
    e.strands = strands.num_strands();
    e.points = strands.num_points();
    e.lo = Vec3d(1e300, 1e300, 1e300);
    e.hi = Vec3d(-1e300, -1e300, -1e300);
    auto grow = [&](const Vec3f& p) {
        e.lo = Vec3d(std::min(e.lo.x, double(p.x)), std::min(e.lo.y, double(p.y)), std::min(e.lo.z, double(p.z)));
        e.hi = Vec3d(std::max(e.hi.x, double(p.x)), std::max(e.hi.y, double(p.y)), std::max(e.hi.z, double(p.z)));
    };
    for (const Vec3f& p : strands.points) grow(p);
    if (capture.head) {
        GROOMLIGHT_ASSIGN_OR_RETURN(geometry::HeadMesh head,
                                    geometry::ReadHeadMesh(capture.Resolve(capture.head->mesh)));
        head.Scale(float(capture.head->scale_to_meters));
        e.head_triangles = head.triangles.size();
        for (const Vec3f& p : head.positions) grow(p);
    }
    if (e.lo.x > e.hi.x) e.lo = e.hi = Vec3d(0, 0, 0);
    const double r = capture.hair.radius * 4;  // the fibre, with room for the curve's bulge
    e.lo = e.lo - Vec3d(r, r, r);
    e.hi = e.hi + Vec3d(r, r, r);
    const splat::StrandGaussians gaussians = splat::BuildStrandGaussians(strands, capture.hair.radius, {});
    for (const capture::Camera& cam : capture.cameras) {
        e.covered_pixels.push_back(CoveredPixels(cam, e.lo, e.hi));
        double footprint = 0;
        for (const splat::ProjectedGaussian& p : splat::ProjectGaussians(gaussians, cam))
            if (p.visible) footprint += double(p.x1 - p.x0 + 1) * double(p.y1 - p.y0 + 1);
        e.splat_footprint.push_back(footprint);
    }
    return e;
}

FitEstimate EstimateStage1(const capture::Capture& capture, const SceneExtent& extent, const stage1::Stage1Options& o) {
    FitEstimate est;
    const std::vector<CameraFrames> cams = FramesPerCamera(capture, o.use_back_lit);
    int depth = o.bounces;
    for (int b : o.bounce_candidates) depth = std::max(depth, o.select_bounces ? b : o.bounces);
    const size_t words = (capture.lights.size() + 63) / 64;
    const double per_path =
        double(depth) * double(sizeof(stage1::CacheVertex) + 8 * words) + double(sizeof(stage1::CachedPath));
    double caches = 0, largest = 0, vertices = 0, traced = 0, cameras_used = 0;
    // Memory at the larger of the two sample counts; time at their mean over the run.
    const int most_spp = std::max(o.cache_spp, o.tail_cache_spp);
    const double mean_spp = o.tail_cache_spp > 0
        ? o.average_from * o.cache_spp + (1 - o.average_from) * o.tail_cache_spp
        : double(o.cache_spp);
    for (size_t c = 0; c < cams.size(); ++c) {
        if (cams[c].train.empty()) continue;
        const capture::Camera& cam = capture.cameras[c];
        const double paths = double(extent.covered_pixels[c]) * most_spp;
        const double bytes = paths * per_path + (double(cam.width) * cam.height + 1) * sizeof(uint32_t);
        caches += bytes;
        largest = std::max(largest, bytes);
        vertices += paths * depth * mean_spp / most_spp;
        traced += RenderSeconds(extent.covered_pixels[c], mean_spp, depth, cams[c].train_lights.size());
        cameras_used += 1;
    }
    est.memory = {{"program", kProgramBytes},
                  {"frames", FrameBytes(capture)},
                  {"path caches", caches},
                  {"a cache being rebuilt", 2 * largest},
                  {"geometry", double(extent.points) * 128 + double(extent.head_triangles) * 96}};
    // Fits: the bounce probe (an eighth of the iterations), the selection's candidates and the final.
    const int refreshes = 1 + (o.refresh_every > 0 ? (o.iterations - 1) / o.refresh_every : o.iterations);
    const double fit_seconds = refreshes * traced +
        double(o.iterations) * o.batch * (cameras_used > 0 ? vertices / cameras_used : 0) * kSecondsPerLossVertex;
    double fits = 1;
    if (o.select_correctives && o.variant == stage1::Variant::kFull)
        fits += (o.select_volume ? 2 : 1) + double(stage1::VolumeLevels(o.sigma_volume, o.volume_levels).size());
    if (o.select_bounces && o.bounce_candidates.size() > 1) fits += 1.0 / 8;
    est.core_seconds = fits * fit_seconds;
    for (size_t c = 0; c < cams.size(); ++c) {
        const uint64_t covered = extent.covered_pixels[c];
        if (o.select_bounces && o.bounce_candidates.size() > 1)
            for (int b : o.bounce_candidates)
                est.core_seconds += 2 * RenderSeconds(covered, o.bounce_spp, b, cams[c].train_lights.size());
        if (o.heldout_spp > 0) est.core_seconds += RenderSeconds(covered, o.heldout_spp, depth, cams[c].test.size());
    }
    return est;
}

FitEstimate EstimateStage2(const capture::Capture& capture, const SceneExtent& extent, const stage2::Stage2Options& o) {
    FitEstimate est;
    const std::vector<CameraFrames> cams = FramesPerCamera(capture, false);
    // The largest candidate the selection may try.
    int view = o.model.view_degree, light = o.model.light_degree, anchors = o.model.anchors;
    double fraction = o.model.strand_fraction;
    double candidates = 1;
    if (o.select) {
        for (int v : o.view_degrees) view = std::max(view, v);
        for (int l : o.light_degrees) light = std::max(light, l);
        for (int k : o.anchor_counts) anchors = std::max(anchors, k);
        for (double f : o.strand_fractions) fraction = std::max(fraction, f);
        candidates = double(o.view_degrees.size() + o.light_degrees.size() + o.anchor_counts.size() + o.ridges.size() +
                            o.strand_fractions.size());
    }
    const double nvl = double(splat::ShCount(view)) * splat::ShCount(light);
    const double gaussians = double(extent.strands) * fraction * o.model.segments;
    const double cols = double(extent.strands) * fraction * anchors * 3 * nvl;
    const double scale = fraction * o.model.segments / 8.0;  // the footprint was measured at 8, every strand
    double targets = 0, entries = 0, rows = 0, pass = 0, largest_pixels = 0;
    for (size_t c = 0; c < cams.size(); ++c) {
        const capture::Camera& cam = capture.cameras[c];
        const double n = double(cams[c].train.size()), pixels = double(cam.width) * cam.height;
        if (n == 0) continue;
        targets += n * pixels * 3 * sizeof(float);
        entries += extent.splat_footprint[c] * scale;
        rows += n * double(extent.covered_pixels[c]) * 3;
        pass += n * extent.splat_footprint[c] * scale * kSecondsPerSplatEntry;
        largest_pixels = std::max(largest_pixels, pixels);
        est.core_seconds +=
            RenderSeconds(extent.covered_pixels[c], o.target_spp, o.bounces, cams[c].train_lights.size());
        est.core_seconds += RenderSeconds(extent.covered_pixels[c], o.eval_spp, o.bounces, cams[c].test.size());
    }
    const double lights = double(capture.lights.size());
    const double preconditioner = std::min(cols * nvl, double(o.block_preconditioner_limit));
    est.memory = {{"program", kProgramBytes},
                  {"frames", FrameBytes(capture)},
                  {"targets", targets},
                  {"compositing weights", entries * 8 + largest_pixels * 64},
                  {"light terms", lights * gaussians * (1 + splat::ShCount(light)) * sizeof(double)},
                  {"solver vectors", rows * 3 * sizeof(double) + cols * 6 * sizeof(double)},
                  {"preconditioner", std::max(preconditioner, cols) * sizeof(double)},
                  {"geometry", double(extent.points) * 128 + double(extent.head_triangles) * 96}};
    pass += double(capture.frames.size()) * cols * kSecondsPerCoefficient;
    est.core_seconds +=
        candidates * o.max_iterations * 2 * pass + lights * gaussians * (kSecondsPerVertex + kSecondsPerLightAtVertex);
    return est;
}

FitEstimate EstimateJob(const capture::Capture& capture, const SceneExtent& extent, const FitConfig& config,
                        int stage) {
    if (stage == 1) return EstimateStage1(capture, extent, config.stage1);
    stage2::Stage2Options o = config.stage2;
    if (config.stage1.select_bounces)
        for (int b : config.stage1.bounce_candidates) o.bounces = std::max(o.bounces, b);
    return EstimateStage2(capture, extent, o);
}

double FitEstimate::peak_bytes() const {
    double sum = 0;
    for (const CostTerm& t : memory) sum += t.bytes;
    return sum;
}

std::string FormatBytes(double bytes) {
    const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB"};
    int u = 0;
    while (bytes >= 1024 && u < 5) bytes /= 1024, ++u;
    char buf[32];
    std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.1f %s", bytes, units[u]);
    return buf;
}

std::string FormatSeconds(double seconds) {
    char buf[32];
    if (seconds < 120) std::snprintf(buf, sizeof buf, "%.0f s", seconds);
    else if (seconds < 7200) std::snprintf(buf, sizeof buf, "%.0f min", seconds / 60);
    else std::snprintf(buf, sizeof buf, "%.1f h", seconds / 3600);
    return buf;
}

std::string FitEstimate::Describe() const {
    std::string terms;
    for (const CostTerm& t : memory) terms += StrCat(terms.empty() ? "" : ", ", t.what, " ", FormatBytes(t.bytes));
    return StrCat("at most ", FormatBytes(peak_bytes()), " (", terms, "), about ", FormatSeconds(core_seconds),
                  " of one core");
}

}  // namespace groomlight::pipeline
