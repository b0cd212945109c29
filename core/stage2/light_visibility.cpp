#include "core/stage2/light_visibility.h"

#include <cmath>

#include <tbb/parallel_for.h>

namespace groomlight::stage2 {

std::vector<float> PointLightVisibility(const render::HairScene& scene, const splat::StrandGaussians& set,
                                        const Vec3d& light) {
    std::vector<float> vis(set.gaussians.size(), 1.f);
    tbb::parallel_for(size_t(0), set.gaussians.size(), [&](size_t i) {
        const splat::Gaussian3D& g = set.gaussians[i];
        uint32_t strand = set.source_strand[g.strand];
        int open = 0;
        for (int k = 0; k < kVisibilityRays; ++k) {
            float t = (float(k) + 0.5f) / float(kVisibilityRays) * 2.f - 1.f;  // along the segment
            Vec3f org = g.mean + g.axis * (t * g.sigma_long);
            Vec3d d = light - Vec3d(org);
            double len = Length(d);
            if (!(len > 0)) {
                ++open;
                continue;
            }
            open += !scene.Occluded(org, Vec3f(d / len), 1e-5f, float(len) * (1 - 1e-4f), strand);
        }
        vis[i] = float(open) / float(kVisibilityRays);
    });
    return vis;
}

std::vector<float> EnvironmentVisibility(const render::HairScene& scene, const splat::StrandGaussians& set,
                                         const render::Environment& env, int samples) {
    // A (0,2) sequence: u0 = (j + 0.5) / n, u1 = radical inverse of j in base 2.
    std::vector<Vec3f> dirs;
    for (int j = 0; j < samples; ++j) {
        uint32_t bits = uint32_t(j);
        bits = (bits << 16) | (bits >> 16);
        bits = ((bits & 0x55555555u) << 1) | ((bits & 0xAAAAAAAAu) >> 1);
        bits = ((bits & 0x33333333u) << 2) | ((bits & 0xCCCCCCCCu) >> 2);
        bits = ((bits & 0x0F0F0F0Fu) << 4) | ((bits & 0xF0F0F0F0u) >> 4);
        bits = ((bits & 0x00FF00FFu) << 8) | ((bits & 0xFF00FF00u) >> 8);
        float u1 = float(bits) * 2.3283064365386963e-10f;
        dirs.push_back(env.SampleDirection((float(j) + 0.5f) / float(samples), u1).direction);
    }
    std::vector<float> vis(set.gaussians.size(), 1.f);
    tbb::parallel_for(size_t(0), set.gaussians.size(), [&](size_t i) {
        const splat::Gaussian3D& g = set.gaussians[i];
        uint32_t strand = set.source_strand[g.strand];
        int open = 0;
        for (const Vec3f& d : dirs) open += !scene.Occluded(g.mean, d, 1e-5f, 1e30f, strand);
        vis[i] = float(open) / float(dirs.size());
    });
    return vis;
}

}  // namespace groomlight::stage2
