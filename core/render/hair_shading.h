// The one shading function of a path vertex, shared by the renderer and the stage-1 path cache:
// hair scatters by the Chiang BSDF in its (possibly rotated) fibre frame, the head is a
// Lambertian. Effects outside the fitted model reach the hair shading through one narrow
// extension point, HairShadingHook (the synthetic truth implements it for its extra lobes).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "core/base/rng.h"
#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/bsdf/chiang_hair.h"
#include "core/bsdf/hair_frame.h"
#include "core/render/hair_material.h"
#include "core/render/hair_scene.h"

namespace groomlight::render {

class HeadTexture;

/// What a vertex scatters toward any direction, prepared once for every light and the
/// continuation.
struct VertexShading {
    bool hair = false;
    Vec3f normal;  ///< the head's (facing the ray)
    Vec3f head_albedo;
    uint32_t strand = kNoStrand;
    bsdf::HairFrame<double> frame;
    std::optional<bsdf::ChiangHair<double>> bsdf;
    bsdf::ChiangHair<double>::Outgoing outgoing{};
    Vec3d wo_local;
    const HairShadingHook* hook = nullptr;
};

/// `wo` is the unit direction toward the previous vertex. The head's albedo is `head_texture`'s
/// at the hit when there is one, else `head_albedo`.
VertexShading ShadeVertex(const SurfaceHit& hit, const Vec3f& wo, const HairMaterial& material,
                          const Vec3f& head_albedo, const HeadTexture* head_texture);

/// F(wo, wi) = f |cos| for hair, albedo / pi |cos| for the head, toward the world direction
/// `wi`. `pdf` (when given) gets the density of sampling wi; `extra` gets the hook's lobe.
Vec3f EvalScattering(const VertexShading& s, const Vec3f& wi, float* pdf, float& extra);

/// The hair BSDF's F alone, in double (the stage-1 re-weighting's ratios).
Vec3d EvalHairProjected(const VertexShading& s, const Vec3f& wi);

struct Continuation {
    Vec3f wi, weight;  ///< direction and throughput weight F / pdf
    float pdf = 0;
    bool ok = false;
};
/// Samples the continuation: the hair BSDF (four random numbers) or a cosine-weighted
/// hemisphere on the head (two).
Continuation SampleContinuation(const VertexShading& s, Pcg32& rng);

/// A point light as seen from `origin`: unit direction, squared and plain distance.
struct LightPath {
    Vec3f wi;
    float d2 = 0, d = 0;
    bool ok = false;  ///< false at the light itself
};
LightPath ToLight(const Vec3f& origin, const Vec3d& light_position);

}  // namespace groomlight::render
