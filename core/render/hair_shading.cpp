#include "core/render/hair_shading.h"

#include "core/render/head_texture.h"

#include <algorithm>
#include <cmath>

#include "core/base/strings.h"

namespace groomlight::render {
namespace {

constexpr float kPiF = 3.14159265358979f;

Vec3f CosineHemisphere(const Vec3f& n, float u0, float u1, float& pdf) {
    float r = std::sqrt(u0), phi = 2 * kPiF * u1;
    float x = r * std::cos(phi), y = r * std::sin(phi), z = std::sqrt(std::max(0.f, 1 - u0));
    Vec3f a = std::abs(n.x) < 0.9f ? Vec3f(1, 0, 0) : Vec3f(0, 1, 0);
    Vec3f b1 = Normalize(Cross(a, n)), b2 = Cross(n, b1);
    pdf = z / kPiF;
    return b1 * x + b2 * y + n * z;
}

}  // namespace

Status CheckOptionalArray(const char* name, size_t have, size_t want, const char* what) {
    if (have == 0 || have == want) return Status();
    return absl::InvalidArgumentError(StrCat("material: ", name, " has ", have, " entries for ", want, " ", what));
}

Status CheckMaterial(const HairMaterial& material, const geometry::StrandSet& strands) {
    const size_t np = strands.num_points();
    GROOMLIGHT_RETURN_IF_ERROR(CheckOptionalArray("point_sigma_a", material.point_sigma_a.size(), np, "strand points"));
    GROOMLIGHT_RETURN_IF_ERROR(
        CheckOptionalArray("point_rotation", material.point_rotation.size(), np, "strand points"));
    if (material.hook) return material.hook->CheckStrandCount(strands.num_strands());
    return Status();
}

VertexShading ShadeVertex(const SurfaceHit& hit, const Vec3f& wo, const HairMaterial& m, const Vec3f& head_albedo,
                          const HeadTexture* head_texture) {
    VertexShading s;
    s.hair = hit.kind == SurfaceHit::Kind::kHair;
    s.normal = hit.normal;
    s.head_albedo = !s.hair && head_texture ? head_texture->At(hit.point, hit.u, hit.v) : head_albedo;
    if (!s.hair) return s;
    s.strand = hit.strand;
    s.hook = m.hook;
    s.frame = bsdf::HairFrame<double>::FromTangentNormal(Vec3d(hit.tangent), Vec3d(hit.normal));
    const float u = hit.u;
    Vec3f sigma = m.sigma_a;
    if (!m.point_sigma_a.empty()) sigma = m.point_sigma_a[hit.point] * (1 - u) + m.point_sigma_a[hit.point + 1] * u;
    if (!m.point_rotation.empty()) {
        Vec3f r = m.point_rotation[hit.point] * (1 - u) + m.point_rotation[hit.point + 1] * u;
        s.frame = s.frame.Rotated(Vec3d(r));
    }
    const double roughness = m.hook ? m.hook->RoughnessScale(hit.strand) : 1.0;
    s.bsdf.emplace(double(hit.h), double(m.eta), bsdf::Rgb<double>(sigma.x, sigma.y, sigma.z),
                   double(m.beta_m) * roughness, double(m.beta_n) * roughness, double(m.alpha_degrees));
    s.wo_local = s.frame.ToLocal(Vec3d(wo));
    s.outgoing = s.bsdf->Prepare(s.wo_local);
    return s;
}

Vec3f EvalScattering(const VertexShading& s, const Vec3f& wi, float* pdf, float& extra) {
    extra = 0;
    if (!s.hair) {
        float c = std::max(0.f, Dot(wi, s.normal));
        if (pdf) *pdf = c / kPiF;
        return s.head_albedo * (c / kPiF);
    }
    Vec3d wl = s.frame.ToLocal(Vec3d(wi));
    if (s.hook) extra = s.hook->ExtraProjected(s.strand, s.wo_local, wl);
    bsdf::Rgb<double> F;
    if (pdf) {
        double p_bsdf = 0;
        F = s.bsdf->EvalProjectedWithPdf(s.outgoing, wl, p_bsdf);
        *pdf = float(p_bsdf);
    } else {
        F = s.bsdf->EvalProjected(s.outgoing, wl);
    }
    return Vec3f(float(F.x), float(F.y), float(F.z));
}

Vec3d EvalHairProjected(const VertexShading& s, const Vec3f& wi) {
    bsdf::Rgb<double> F = s.bsdf->EvalProjected(s.outgoing, s.frame.ToLocal(Vec3d(wi)));
    return Vec3d(F.x, F.y, F.z);
}

Continuation SampleContinuation(const VertexShading& s, Pcg32& rng) {
    Continuation c;
    if (s.hair) {
        // Drawn last to first: the order in which earlier releases passed them, so that a seed
        // keeps its images.
        double u3 = rng.NextDouble(), u2 = rng.NextDouble(), u1 = rng.NextDouble(), u0 = rng.NextDouble();
        auto smp = s.bsdf->Sample(s.outgoing, u0, u1, u2, u3);
        if (!(smp.pdf > 0)) return c;
        c.wi = Vec3f(s.frame.FromLocal(smp.wi));
        double cos = std::abs(smp.wi.z);
        c.weight =
            Vec3f(float(smp.f.x * cos / smp.pdf), float(smp.f.y * cos / smp.pdf), float(smp.f.z * cos / smp.pdf));
        c.pdf = float(smp.pdf);
    } else {
        float u1 = rng.NextFloat(), u0 = rng.NextFloat();  // last to first, as above
        c.wi = CosineHemisphere(s.normal, u0, u1, c.pdf);
        if (!(c.pdf > 0)) return c;
        c.weight = s.head_albedo;
    }
    c.ok = true;
    return c;
}

LightPath ToLight(const Vec3f& origin, const Vec3d& light_position) {
    LightPath l;
    Vec3f to = Vec3f(light_position) - origin;
    l.d2 = LengthSquared(to);
    if (!(l.d2 > 0)) return l;
    l.d = std::sqrt(l.d2);
    l.wi = to / l.d;
    l.ok = true;
    return l;
}

}  // namespace groomlight::render
