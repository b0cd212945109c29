#include "core/stage1/stage1_params.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace groomlight::stage1 {

const char* GroupName(Group g) {
    switch (g) {
        case Group::kGlobal: return "globals";
        case Group::kSigma: return "sigma_a volume";
        case Group::kRotation: return "rotation correctives";
        case Group::kGain: return "light gains";
        case Group::kHead: return "head albedo";
    }
    return "?";
}

const ParamInfo& InfoOf(ParamId id) {
    using P = Stage1Params;
    static const ParamInfo kRegistry[] = {
        {"beta_m", Group::kGlobal, Reparam::kSigmoid, P::kBetaMin, P::kBetaMax, 6, 1},
        {"beta_n", Group::kGlobal, Reparam::kSigmoid, P::kBetaMin, P::kBetaMax, 7, 1},
        {"alpha_degrees", Group::kGlobal, Reparam::kTanh, -P::kAlphaMax, P::kAlphaMax, 8, 1},
        {"eta", Group::kGlobal, Reparam::kSigmoid, P::kEtaMin, P::kEtaMax, 9, 1},
        {"sigma_a", Group::kSigma, Reparam::kExp, 0, 0, 0, 3},
        {"rotation", Group::kRotation, Reparam::kTanh, 0, 0, 3, 3},  // bound: the fit's max_rotation_degrees
        {"gain", Group::kGain, Reparam::kExp, 0, 0, -1, 3},
        {"head_albedo", Group::kHead, Reparam::kSigmoid, P::kAlbedoMin, P::kAlbedoMax, -1, 3},
    };
    return kRegistry[int(id)];
}

namespace {
double Sigmoid(double x) { return 1 / (1 + std::exp(-x)); }
double BoundOf(const ParamInfo& info, double hi) { return hi > 0 ? hi : info.hi; }
}  // namespace

double ToPhysical(const ParamInfo& info, double raw, double hi) {
    switch (info.reparam) {
        case Reparam::kSigmoid: return info.lo + (info.hi - info.lo) * Sigmoid(raw);
        case Reparam::kTanh: {
            double b = BoundOf(info, hi);
            return b * std::tanh(raw / b);
        }
        case Reparam::kExp: return std::exp(raw);
    }
    return 0;
}

double ToRaw(const ParamInfo& info, double physical, double hi) {
    switch (info.reparam) {
        case Reparam::kSigmoid: {
            double p = (physical - info.lo) / (info.hi - info.lo);
            return std::log(p / (1 - p));
        }
        case Reparam::kTanh: {
            double b = BoundOf(info, hi);
            return b * std::atanh(physical / b);
        }
        case Reparam::kExp: return std::log(physical);
    }
    return 0;
}

double Jacobian(const ParamInfo& info, double raw, double hi) {
    switch (info.reparam) {
        case Reparam::kSigmoid: {
            double s = Sigmoid(raw);
            return (info.hi - info.lo) * s * (1 - s);
        }
        case Reparam::kTanh: {
            double t = std::tanh(raw / BoundOf(info, hi));
            return 1 - t * t;
        }
        case Reparam::kExp: return std::exp(raw);
    }
    return 0;
}

Stencil VolumeStencil(const VolumeSize& size, const Vec3f& uvw) {
    // Texel centres at (i + 0.5) / n; outside the outer centres the value is held constant.
    auto axis = [](float t, int n, int& i0, float& f) {
        float x = std::clamp(t, 0.f, 1.f) * float(n) - 0.5f;
        x = std::clamp(x, 0.f, float(n - 1));
        i0 = std::min(int(x), std::max(0, n - 2));
        f = n > 1 ? x - float(i0) : 0.f;
    };
    int iu, iv, iw;
    float fu, fv, fw;
    axis(uvw.x, size.width, iu, fu);
    axis(uvw.y, size.height, iv, fv);
    axis(uvw.z, size.layers, iw, fw);
    Stencil s;
    int k = 0;
    for (int dw = 0; dw < 2; ++dw)
        for (int dv = 0; dv < 2; ++dv)
            for (int du = 0; du < 2; ++du, ++k) {
                int w = std::min(iw + dw, size.layers - 1), v = std::min(iv + dv, size.height - 1),
                    u = std::min(iu + du, size.width - 1);
                s.texel[size_t(k)] = uint32_t((w * size.height + v) * size.width + u);
                s.weight[size_t(k)] = (dw ? fw : 1 - fw) * (dv ? fv : 1 - fv) * (du ? fu : 1 - fu);
            }
    return s;
}

Stage1Params::Stage1Params(VolumeSize sigma, VolumeSize rotation, size_t lights, double max_rotation_degrees)
    : sigma_size_(sigma), rotation_size_(rotation), lights_(lights),
      max_rotation_(max_rotation_degrees * 3.14159265358979323846 / 180) {
    raw_.assign(kGlobals + 3 * sigma.texels() + 3 * rotation.texels() + 3 * lights + 3, 0.0);
    SetHeadAlbedo(Vec3d(render::DefaultHeadAlbedo()));
}

void Stage1Params::SetHeadAlbedo(const Vec3d& albedo) {
    for (int c = 0; c < 3; ++c) {
        double a = std::clamp(albedo[size_t(c)], 2 * kAlbedoMin, kAlbedoMax - kAlbedoMin);
        raw_[head_offset() + size_t(c)] = ToRaw(InfoOf(ParamId::kHeadAlbedo), a, 0);
    }
}

void Stage1Params::SetGlobals(double beta_m, double beta_n, double alpha_degrees, double eta) {
    const double values[kGlobals] = {beta_m, beta_n, alpha_degrees, eta};
    for (int i = 0; i < kGlobals; ++i) raw_[size_t(i)] = ToRaw(InfoOf(ParamId(i)), values[i], 0);
}

void Stage1Params::Initialise(double beta_m, double beta_n, double alpha_degrees, double eta, const Vec3d& sigma_a) {
    SetGlobals(beta_m, beta_n, alpha_degrees, eta);
    for (size_t t = 0; t < sigma_size_.texels(); ++t)
        for (int c = 0; c < 3; ++c)
            raw_[sigma_offset() + 3 * t + size_t(c)] = std::log(std::max(1e-6, sigma_a[size_t(c)]));
    std::fill(raw_.begin() + long(rotation_offset()), raw_.begin() + long(head_offset()), 0.0);
}

Group Stage1Params::GroupOf(size_t i) const {
    if (i < size_t(kGlobals)) return Group::kGlobal;
    if (i < rotation_offset()) return Group::kSigma;
    if (i < gain_offset()) return Group::kRotation;
    if (i < head_offset()) return Group::kGain;
    return Group::kHead;
}

Vec3d Stage1Params::SigmaAt(const Stencil& s) const {
    Vec3d out;
    for (size_t k = 0; k < 8; ++k)
        for (int c = 0; c < 3; ++c) out[size_t(c)] += s.weight[k] * SigmaTexel(s.texel[k], c);
    return out;
}

std::vector<Vec3d> Stage1Params::SigmaTexelValues() const {
    std::vector<Vec3d> v(sigma_size_.texels());
    for (size_t t = 0; t < v.size(); ++t) v[t] = {SigmaTexel(t, 0), SigmaTexel(t, 1), SigmaTexel(t, 2)};
    return v;
}

std::vector<Vec3d> Stage1Params::RotationTexelValues() const {
    std::vector<Vec3d> v(rotation_size_.texels());
    for (size_t t = 0; t < v.size(); ++t) v[t] = {RotationTexel(t, 0), RotationTexel(t, 1), RotationTexel(t, 2)};
    return v;
}

render::HairMaterial Stage1Params::ToMaterial(const std::vector<Vec3f>& point_uvw) const {
    return ToMaterial(point_uvw, {}, {});
}

render::HairMaterial Stage1Params::ToMaterial(const std::vector<Vec3f>& point_uvw,
                                              const std::vector<Stencil>& sigma_stencils,
                                              const std::vector<Stencil>& rotation_stencils) const {
    render::HairMaterial m;
    m.beta_m = float(beta_m());
    m.beta_n = float(beta_n());
    m.alpha_degrees = float(alpha_degrees());
    m.eta = float(eta());
    // Texel values once and cached stencils: a fit calls this for every cache it traces and every
    // frame it validates.
    const std::vector<Vec3d> sigma = SigmaTexelValues(), rotation = RotationTexelValues();
    m.point_sigma_a.resize(point_uvw.size());
    m.point_rotation.resize(point_uvw.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, point_uvw.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t p = r.begin(); p < r.end(); ++p) {
            m.point_sigma_a[p] =
                Vec3f(InterpolateTexels(PointStencil(sigma_stencils, sigma_size_, point_uvw, p), sigma));
            m.point_rotation[p] =
                Vec3f(InterpolateTexels(PointStencil(rotation_stencils, rotation_size_, point_uvw, p), rotation));
        }
    });
    m.sigma_a =
        m.point_sigma_a.empty() ? Vec3f(SigmaAt(VolumeStencil(sigma_size_, {0.5f, 0.5f, 0.f}))) : m.point_sigma_a[0];
    return m;
}

}  // namespace groomlight::stage1
