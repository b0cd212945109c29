// Path tracer throughput on the Sintel hair (11,400 strands) against the raw Embree intersection
// rate of the same curves, for linear and B-spline round curves; and the Fig. 3 trade-off: time
// per frame for 1, 4 and 8 bounces with the error against a high-spp render of the same count.
//
// Usage: bench_render [--quick]   (quick: smaller images and fewer repeats)
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include <tbb/parallel_for.h>

#include "core/base/rng.h"
#include "core/geometry/strand_io.h"
#include "core/render/path_tracer.h"

#include "bench/bench_stats.h"

using namespace groomlight;
using bench::Median;
using bench::PeakRssMiB;

namespace {

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// Rays per second of bare closest-hit queries, in parallel like the renderer.
double IntersectionRate(const render::HairScene& scene, const std::vector<Vec3f>& org, const std::vector<Vec3f>& dir) {
    double t0 = Now();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, org.size(), 4096), [&](const auto& r) {
        volatile float sink = 0;
        for (size_t i = r.begin(); i < r.end(); ++i) sink = sink + scene.IntersectDistance(org[i], dir[i]);
    });
    return double(org.size()) / (Now() - t0);
}

double Psnr(const capture::Image& a, const capture::Image& ref) {
    double se = 0, peak = 0;
    size_t n = 0;
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x)
            for (int c = 0; c < 3; ++c) {
                double d = a.at(x, y, c) - ref.at(x, y, c);
                se += d * d;
                peak = std::max(peak, double(ref.at(x, y, c)));
                ++n;
            }
    return 10 * std::log10(peak * peak / (se / double(n)));
}

}  // namespace

int main(int argc, char** argv) {
    bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
    auto strands = geometry::ReadStrands(std::string(GROOMLIGHT_SHARED_DATA) + "/sintel/sintel_hair_16pt.tfx");
    auto head = geometry::ReadHeadMesh(std::string(GROOMLIGHT_SHARED_DATA) + "/sintel/head.obj");
    if (!strands.ok() || !head.ok()) {
        std::fprintf(stderr, "cannot read Sintel data\n");
        return 1;
    }
    const int size = quick ? 128 : 256, repeats = quick ? 3 : 5;
    capture::Camera cam = capture::Camera::LookAt("bench", size, size, {0.25, 1.62, 0.45}, {0, 1.55, 0}, {0, 1, 0}, 30);
    render::Lighting lighting;
    lighting.point_lights = {{"key", {0.6, 2.2, 0.8}, {0.5, 0.5, 0.5}}};
    render::HairMaterial material;
    std::printf("Sintel hair: %zu strands, %zu points; %dx%d, 16 spp, 8 bounces; median of %d runs\n",
                strands->num_strands(), strands->num_points(), size, size, repeats);
    std::printf("%-8s %12s %12s %12s %10s %12s %10s\n", "basis", "PT Mrays/s", "prim Mray/s", "incoh Mray/s", "PT/prim",
                "PT/incoh", "frame s");
    for (render::CurveBasis basis : {render::CurveBasis::kLinear, render::CurveBasis::kBSpline}) {
        auto scene = render::HairScene::Create(*strands, &*head, {basis, 4e-5f});
        if (!scene.ok()) {
            std::fprintf(stderr, "%s\n", std::string(scene.status().message()).c_str());
            return 1;
        }
        // Primary rays through every pixel centre (x16 jittered) and incoherent rays: random
        // origins inside the hair's bounds, uniform directions.
        std::vector<Vec3f> po, pd, io, id;
        Pcg32 rng(5);
        Vec3f eye(cam.Position());
        for (int s = 0; s < 16; ++s)
            for (int y = 0; y < size; ++y)
                for (int x = 0; x < size; ++x) {
                    po.push_back(eye);
                    pd.push_back(Vec3f(cam.PixelDirection(x + rng.NextDouble() - 0.5, y + rng.NextDouble() - 0.5)));
                }
        Vec3f lo = (*scene)->bounds_min(), hi = (*scene)->bounds_max();
        for (size_t i = 0; i < po.size(); ++i) {
            io.push_back({lo.x + (hi.x - lo.x) * rng.NextFloat(), lo.y + (hi.y - lo.y) * rng.NextFloat(),
                          lo.z + (hi.z - lo.z) * rng.NextFloat()});
            float z = 1 - 2 * rng.NextFloat(), phi = 6.2831853f * rng.NextFloat(),
                  r = std::sqrt(std::max(0.f, 1 - z * z));
            id.push_back({r * std::cos(phi), r * std::sin(phi), z});
        }
        std::vector<double> pt, prim, incoh, frame;
        for (int k = 0; k < repeats; ++k) {
            render::RenderSettings settings;
            settings.spp = 16;
            settings.max_bounces = 8;
            settings.seed = uint64_t(k + 1);
            render::RenderStats stats;
            auto image = render::RenderImage(**scene, material, cam, lighting, settings, &stats);
            if (!image.ok()) return 1;
            pt.push_back(double(stats.total_rays()) / stats.seconds);
            frame.push_back(stats.seconds);
            prim.push_back(IntersectionRate(**scene, po, pd));
            incoh.push_back(IntersectionRate(**scene, io, id));
        }
        std::printf("%-8s %12.3f %12.3f %12.3f %10.3f %12.3f %10.3f\n", render::CurveBasisName(basis), Median(pt) / 1e6,
                    Median(prim) / 1e6, Median(incoh) / 1e6, Median(pt) / Median(prim), Median(pt) / Median(incoh),
                    Median(frame));
    }

    // Fig. 3 trade-off: bounces vs time and error (PSNR over the image against a 32x-spp render
    // of the same bounce count, linear curves).
    auto scene = render::HairScene::Create(*strands, &*head, {render::CurveBasis::kLinear, 4e-5f});
    const int small = quick ? 64 : 128, ref_factor = quick ? 16 : 32;
    capture::Camera cam2 = capture::Camera::LookAt("b", small, small, {0.25, 1.62, 0.45}, {0, 1.55, 0}, {0, 1, 0}, 30);
    std::printf("\nbounces vs time (%dx%d, 16 spp; reference %d spp of the same bounce count)\n", small, small,
                16 * ref_factor);
    std::printf("%-8s %10s %14s %12s\n", "bounces", "frame s", "vs 1 bounce", "PSNR dB");
    double base = 0;
    for (int bounces : {1, 4, 8}) {
        render::RenderSettings settings;
        settings.spp = 16;
        settings.max_bounces = bounces;
        std::vector<double> times;
        StatusOr<capture::Image> image = absl::UnknownError("");
        for (int k = 0; k < repeats; ++k) {
            settings.seed = uint64_t(100 + k);
            render::RenderStats stats;
            image = render::RenderImage(**scene, material, cam2, lighting, settings, &stats);
            times.push_back(stats.seconds);
        }
        render::RenderSettings ref_settings = settings;
        ref_settings.spp = 16 * ref_factor;
        ref_settings.seed = 7777;
        auto ref = render::RenderImage(**scene, material, cam2, lighting, ref_settings);
        if (!image.ok() || !ref.ok()) return 1;
        double t = Median(times);
        if (bounces == 1) base = t;
        std::printf("%-8d %10.3f %13.2fx %12.2f\n", bounces, t, t / base, Psnr(*image, *ref));
    }
    std::printf("\npeak RSS %.1f MiB\n", PeakRssMiB());
    return 0;
}
