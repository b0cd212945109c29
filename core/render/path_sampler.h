// The one camera-path walk, shared by the renderer (which accumulates light at every vertex)
// and the stage-1 path cache (which records every vertex for re-weighting): intersection,
// shading, continuation sampling, Russian roulette and the random-number order live here
// once, so that a render and a cache with one seed trace the same paths.
#pragma once

#include <algorithm>
#include <cmath>

#include "core/base/rng.h"
#include "core/render/hair_scene.h"
#include "core/render/hair_shading.h"
#include "core/render/walk_settings.h"

namespace groomlight::render {

/// A vertex of a camera path as the walk hands it to its visitor.
struct PathVertex {
    int depth = 0;
    const SurfaceHit* hit = nullptr;
    const VertexShading* shading = nullptr;
    Vec3f wo;  ///< unit, toward the previous vertex
    Vec3f origin;  ///< where shadow and continuation rays leave the surface
    uint32_t self = kNoStrand;  ///< the strand those rays skip
    Vec3f beta;  ///< throughput up to the vertex
};

/// How a path went on from a vertex: the sampled continuation and the Russian-roulette
/// probability applied after it (1 when none).
struct PathStep {
    Continuation continuation;
    float rr_probability = 1;
    bool alive = false;  ///< the path goes on
};

/// Walks the camera ray (org, dir) through `scene`. The visitor gets, in order:
///   Ray(depth)                               for each ray traced;
///   Miss(dir, beta, last_pdf)                when a ray leaves the scene (last_pdf 0: camera ray);
///   Vertex(const PathVertex&, Pcg32&)        at every hit (it may draw random numbers);
///   Step(const PathStep&)                    after each continuation decision but the last bounce's.
template <typename Visitor>
void WalkCameraPath(const HairScene& scene, const HairMaterial& material, const WalkSettings& settings, Vec3f org,
                    Vec3f dir, Pcg32& rng, Visitor& visitor) {
    Vec3f beta(1, 1, 1);
    uint32_t skip = kNoStrand;
    float last_pdf = 0;
    for (int depth = 0; depth < settings.max_bounces; ++depth) {
        SurfaceHit hit = scene.Intersect(org, dir, 0.f, INFINITY, skip);
        visitor.Ray(depth);
        if (hit.kind == SurfaceHit::Kind::kNone) {
            visitor.Miss(dir, beta, last_pdf);
            return;
        }
        const bool hair = hit.kind == SurfaceHit::Kind::kHair;
        PathVertex v;
        v.depth = depth;
        v.hit = &hit;
        v.wo = -Normalize(dir);
        v.origin = hair ? hit.position : hit.position + hit.normal * settings.shadow_epsilon;
        v.self = hair ? hit.strand : kNoStrand;
        v.beta = beta;
        const VertexShading shading = ShadeVertex(hit, v.wo, material, settings.head_albedo, settings.head_texture);
        v.shading = &shading;
        visitor.Vertex(v, rng);
        if (depth + 1 >= settings.max_bounces) return;

        PathStep step;
        step.continuation = SampleContinuation(shading, rng);
        if (step.continuation.ok) {
            beta = Mul(beta, step.continuation.weight);
            step.alive = true;
            if (depth + 1 >= settings.rr_depth) {
                float q = std::min(0.95f, std::max({beta.x, beta.y, beta.z}));
                step.rr_probability = q;
                if (rng.NextFloat() >= q) step.alive = false;
                else beta = beta / q;
            }
            step.alive = step.alive && (beta.x > 0 || beta.y > 0 || beta.z > 0);
        }
        visitor.Step(step);
        if (!step.alive) return;
        org = v.origin;
        dir = step.continuation.wi;
        skip = v.self;
        last_pdf = step.continuation.pdf;
    }
}

}  // namespace groomlight::render
