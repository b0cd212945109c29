// Chiang et al. 2016 hair BSDF ("A Practical and Controllable Hair and Fur Model for Production
// Path Tracing", EGSR 2016): lobes R, TT, TRT plus one residual lobe for all higher orders, the
// d'Eon 2011 longitudinal term and exact importance sampling (d'Eon 2013), exactly as in
// pbrt-v3's HairBSDF; formulas and guards from shared/reference/hair_bsdf.md (section numbers
// below refer to it).
//
// | parameter | meaning                         | range (clamped)  | default | differentiable |
// |-----------|---------------------------------|------------------|---------|----------------|
// | h         | signed offset across the fibre  | [-1, 1]          | hit     | no             |
// | eta       | fibre index of refraction       | >= 1             | 1.55    | yes            |
// | sigma_a   | absorption per unit radius, RGB | >= 0             | melanin | yes            |
// | beta_m    | longitudinal roughness          | [0.01, 1]        | 0.3     | yes            |
// | beta_n    | azimuthal roughness             | [0.01, 1]        | 0.3     | yes            |
// | alpha     | cuticle tilt, degrees           | any              | 2       | yes            |
//
// Frame (pbrt): x = fibre tangent (root to tip), z = shading normal, y = z x x; wo points to the
// viewer, wi to the light, both unit and in this local frame. sin(theta) = w.x, phi =
// atan2(w.z, w.y). The model is not reciprocal. Every function is templated on the scalar T
// (float, double, Dual<N>); sampling is for plain scalars.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "core/base/vec.h"
#include "core/bsdf/dual.h"

namespace groomlight::bsdf {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr int kPMax = 3;

template <typename T>
using Rgb = Vec3<T>;

/// pbrt-v3 Spectrum::y() luminance weights.
template <typename T>
inline T Luminance(const Rgb<T>& c) {
    return 0.212671 * c.x + 0.715160 * c.y + 0.072169 * c.z;
}

template <typename T>
inline T SafeSqrt(const T& x) {
    using std::sqrt;
    // Zero value and derivative at and below 0 (the derivative of sqrt is infinite there).
    if (Value(x) <= 0) return T(0);
    return sqrt(x);
}

template <typename T>
inline T SafeASin(const T& x) {
    using std::asin;
    if (Value(x) >= 1) return T(kPi / 2);
    if (Value(x) <= -1) return T(-kPi / 2);
    return asin(x);
}

template <typename T>
inline T Clamp(const T& x, double lo, double hi) {
    if (Value(x) < lo) return T(lo);
    if (Value(x) > hi) return T(hi);
    return x;
}

/// Unpolarised Fresnel reflectance of a dielectric interface (pbrt-v3 FrDielectric).
template <typename T>
T FrDielectric(T cos_theta_i, T eta_i, T eta_t) {
    using std::abs;
    cos_theta_i = Clamp(cos_theta_i, -1.0, 1.0);
    if (!(Value(cos_theta_i) > 0)) {
        std::swap(eta_i, eta_t);
        cos_theta_i = abs(cos_theta_i);
    }
    T sin_theta_i = SafeSqrt(T(1) - cos_theta_i * cos_theta_i);
    T sin_theta_t = eta_i / eta_t * sin_theta_i;
    if (Value(sin_theta_t) >= 1) return T(1);  // total internal reflection
    T cos_theta_t = SafeSqrt(T(1) - sin_theta_t * sin_theta_t);
    T r_parl = (eta_t * cos_theta_i - eta_i * cos_theta_t) / (eta_t * cos_theta_i + eta_i * cos_theta_t);
    T r_perp = (eta_i * cos_theta_i - eta_t * cos_theta_t) / (eta_i * cos_theta_i + eta_t * cos_theta_t);
    return (r_parl * r_parl + r_perp * r_perp) * 0.5;
}

namespace hair_detail {

/// Modified Bessel function I0, 10 terms (section 3.4); (i!)^2 in 64-bit integers. With `slope`,
/// also the derivative of the same truncated series (so that duals differentiate what is evaluated).
inline double I0Series(double x, double* slope = nullptr) {
    double val = 0, dval = 0, x2i = 1, x2i_1 = 0;  // x^(2i) and x^(2i-1)
    int64_t ifact = 1;
    double i4 = 1;
    for (int i = 0; i < 10; ++i) {
        if (i > 1) ifact *= i;
        double denom = i4 * double(ifact) * double(ifact);
        val += x2i / denom;
        if (i > 0) dval += 2.0 * i * x2i_1 / denom;
        x2i_1 = x2i * x;
        x2i *= x * x;
        i4 *= 4;
    }
    if (slope) *slope = dval;
    return val;
}

template <typename T>
T I0(const T& x) {
    if constexpr (IsDual<T>::value) {
        double slope = 0;
        double v = I0Series(x.v, &slope);
        return detail::Apply(x, v, slope);
    } else {
        return T(I0Series(double(x)));
    }
}

template <typename T>
T LogI0(const T& x) {
    using std::log;
    if (Value(x) > 12) return x + 0.5 * (-std::log(2 * kPi) + log(1.0 / x) + 1.0 / (8.0 * x));
    return log(I0(x));
}

/// The part of M_p that depends on v alone (section 3.4), computed once per lobe: the log of
/// 1 / (2 v sinh(1/v)) in the log form used for small v (2 sinh(1/v) overflows), else the factor.
template <typename T>
T MpNormalisation(const T& v) {
    using std::log;
    using std::sinh;
    if (Value(v) <= 0.1) return -1.0 / v + 0.6931 + log(1.0 / (2.0 * v));
    return 1.0 / (sinh(1.0 / v) * 2.0 * v);
}

/// Longitudinal scattering M_p (section 3.4). v is the lobe variance, `norm` MpNormalisation(v).
template <typename T>
T Mp(const T& cos_theta_i, const T& cos_theta_o, const T& sin_theta_i, const T& sin_theta_o, const T& v,
     const T& norm) {
    using std::exp;
    T a = cos_theta_i * cos_theta_o / v;
    T b = sin_theta_i * sin_theta_o / v;
    if (Value(v) <= 0.1) return exp(LogI0(a) - b + norm);
    return exp(-b) * I0(a) * norm;
}

template <typename T>
T Logistic(T x, const T& s) {
    using std::abs;
    using std::exp;
    x = abs(x);
    T e = exp(-x / s);
    return e / (s * (1.0 + e) * (1.0 + e));
}

template <typename T>
T LogisticCdf(const T& x, const T& s) {
    using std::exp;
    return 1.0 / (1.0 + exp(-x / s));
}

template <typename T>
T Phi(int p, const T& gamma_o, const T& gamma_t) {
    return 2.0 * double(p) * gamma_t - 2.0 * gamma_o + double(p) * kPi;
}

/// N_p (section 3.6); `trim` is 1 / (LogisticCdf(pi, s) - LogisticCdf(-pi, s)), fixed per s.
template <typename T>
T Np(const T& phi, int p, const T& s, const T& gamma_o, const T& gamma_t, const T& trim) {
    T dphi = phi - Phi(p, gamma_o, gamma_t);
    // Wrap into [-pi, pi]; the loop count is tiny because |phi| <= 2 pi and |Phi| <= 4 pi.
    while (Value(dphi) > kPi) dphi -= 2 * kPi;
    while (Value(dphi) < -kPi) dphi += 2 * kPi;
    return Logistic(dphi, s) * trim;
}

inline uint32_t Compact1By1(uint32_t x) {
    x &= 0x55555555;
    x = (x ^ (x >> 1)) & 0x33333333;
    x = (x ^ (x >> 2)) & 0x0f0f0f0f;
    x = (x ^ (x >> 4)) & 0x00ff00ff;
    x = (x ^ (x >> 8)) & 0x0000ffff;
    return x;
}

}  // namespace hair_detail

/// pbrt-v3 DemuxFloat: one float in [0,1) into two 16-bit-grid numbers (section 4).
inline std::array<float, 2> DemuxFloat(float f) {
    auto v = static_cast<uint64_t>(f * 4294967296.0f);
    if (v > 0xffffffffULL) v = 0xffffffffULL;
    uint32_t bits[2] = {hair_detail::Compact1By1(uint32_t(v)), hair_detail::Compact1By1(uint32_t(v >> 1))};
    return {float(bits[0]) / 65536.f, float(bits[1]) / 65536.f};
}

template <typename T>
struct HairSample {
    Vec3<T> wi;
    Rgb<T> f;  ///< f(wo, wi), including 1/|wi.z| like pbrt's HairBSDF::f
    T pdf = 0;  ///< solid-angle pdf of the whole mixture at wi
    int lobe = 0;
};

template <typename T>
class ChiangHair {
public:
    /// What depends on beta_m, beta_n and alpha alone: the same for every fibre of a material,
    /// so a caller shading many vertices with one parameter set computes it once.
    struct LobeConstants {
        std::array<T, kPMax + 1> v, mp_norm;  ///< variance and MpNormalisation per lobe
        T s, trim;  ///< logistic scale and its trimming normalisation
        std::array<T, 3> sin2k_alpha, cos2k_alpha;

        LobeConstants(T beta_m, T beta_n, T alpha_degrees) {
            using std::sin;
            T bm = Clamp(beta_m, 0.01, 1.0), bn = Clamp(beta_n, 0.01, 1.0);
            T bm2 = bm * bm, bm4 = bm2 * bm2, bm8 = bm4 * bm4, bm16 = bm8 * bm8, bm20 = bm16 * bm4;
            T root_v0 = 0.726 * bm + 0.812 * bm2 + 3.7 * bm20;
            v[0] = root_v0 * root_v0;
            v[1] = 0.25 * v[0];
            v[2] = 4.0 * v[0];
            v[3] = v[2];
            for (int p = 0; p <= kPMax; ++p) mp_norm[size_t(p)] = hair_detail::MpNormalisation(v[size_t(p)]);
            T bn2 = bn * bn, bn4 = bn2 * bn2, bn8 = bn4 * bn4, bn16 = bn8 * bn8, bn22 = bn16 * bn4 * bn2;
            s = 0.626657069 * (0.265 * bn + 1.194 * bn2 + 5.372 * bn22);
            trim = 1.0 / (hair_detail::LogisticCdf(T(kPi), s) - hair_detail::LogisticCdf(T(-kPi), s));
            sin2k_alpha[0] = sin(alpha_degrees * (kPi / 180.0));
            cos2k_alpha[0] = SafeSqrt(T(1) - sin2k_alpha[0] * sin2k_alpha[0]);
            for (int i = 1; i < 3; ++i) {
                sin2k_alpha[i] = 2.0 * cos2k_alpha[i - 1] * sin2k_alpha[i - 1];
                cos2k_alpha[i] = cos2k_alpha[i - 1] * cos2k_alpha[i - 1] - sin2k_alpha[i - 1] * sin2k_alpha[i - 1];
            }
        }
    };

    /// Inputs are clamped to the model's valid domain (table above); never fails.
    ChiangHair(T h, T eta, Rgb<T> sigma_a, const LobeConstants& lobes)
        : h_(Clamp(h, -1.0, 1.0)), eta_(Value(eta) < 1 ? T(1) : eta),
          sigma_a_(Clamp(sigma_a.x, 0.0, 1e30), Clamp(sigma_a.y, 0.0, 1e30), Clamp(sigma_a.z, 0.0, 1e30)),
          gamma_o_(SafeASin(h_)), s_(lobes.s), trim_(lobes.trim), v_(lobes.v), mp_norm_(lobes.mp_norm),
          sin2k_alpha_(lobes.sin2k_alpha), cos2k_alpha_(lobes.cos2k_alpha) {}
    ChiangHair(T h, T eta, Rgb<T> sigma_a, T beta_m, T beta_n, T alpha_degrees)
        : ChiangHair(h, eta, sigma_a, LobeConstants(beta_m, beta_n, alpha_degrees)) {}

    struct Geometry {
        T sin_theta_o, cos_theta_o, phi_o, gamma_t, cos_gamma_t, cos_theta_t;
        Rgb<T> transmittance;
    };

    /// Everything the lobes need of wo alone: geometry, A_p, lobe probabilities and the tilted
    /// theta_o per lobe. A vertex lit by many lights (OLAT next-event estimation, the stage-1
    /// engine) prepares it once and evaluates every light against it.
    struct Outgoing {
        Geometry g;
        std::array<Rgb<T>, kPMax + 1> ap;
        std::array<T, kPMax + 1> ap_pdf;
        std::array<T, kPMax> sin_op, cos_op;  ///< tilted, cos not yet made absolute
    };

    Outgoing Prepare(const Vec3<T>& wo) const {
        Outgoing o;
        o.g = ComputeGeometry(wo);
        o.ap = Ap(o.g);
        o.ap_pdf = ApPdf(o.ap);
        for (int p = 0; p < kPMax; ++p) Tilt(p, o.g, o.sin_op[size_t(p)], o.cos_op[size_t(p)]);
        return o;
    }

    /// F = f |wi.z|: what a path tracer multiplies radiance by (no division by the cosine).
    Rgb<T> EvalProjected(const Outgoing& o, const Vec3<T>& wi) const {
        Rgb<T> sum;
        Lobes(wi, o, [&](int p, const T& weight) { sum += o.ap[size_t(p)] * weight; });
        return sum;
    }
    Rgb<T> EvalProjected(const Vec3<T>& wo, const Vec3<T>& wi) const { return EvalProjected(Prepare(wo), wi); }

    /// EvalProjected and Pdf from one pass over the lobes.
    Rgb<T> EvalProjectedWithPdf(const Outgoing& o, const Vec3<T>& wi, T& pdf) const {
        Rgb<T> sum;
        pdf = T(0);
        Lobes(wi, o, [&](int p, const T& weight) {
            sum += o.ap[size_t(p)] * weight;
            pdf += o.ap_pdf[size_t(p)] * weight;
        });
        return sum;
    }
    Rgb<T> EvalProjectedWithPdf(const Vec3<T>& wo, const Vec3<T>& wi, T& pdf) const {
        return EvalProjectedWithPdf(Prepare(wo), wi, pdf);
    }

    /// pbrt-v3 HairBSDF::f: F / |wi.z| when |wi.z| > 0, else F.
    Rgb<T> Eval(const Vec3<T>& wo, const Vec3<T>& wi) const {
        using std::abs;
        Rgb<T> F = EvalProjected(wo, wi);
        T c = abs(wi.z);
        if (Value(c) > 0) F = F / c;
        return F;
    }

    /// Solid-angle pdf of Sample at wi (section 3.7).
    T Pdf(const Vec3<T>& wo, const Vec3<T>& wi) const {
        Outgoing o = Prepare(wo);
        T sum(0);
        Lobes(wi, o, [&](int p, const T& weight) { sum += o.ap_pdf[size_t(p)] * weight; });
        return sum;
    }

    /// Lobe selection probabilities (luminance of A_p, normalised).
    std::array<T, kPMax + 1> LobeProbabilities(const Vec3<T>& wo) const { return ApPdf(Ap(ComputeGeometry(wo))); }

    /// Samples wi from four uniform numbers: lobe, azimuth, longitudinal xi1, cone angle xi2.
    /// `abs_cos_tilted` takes |cos theta_o'| before sampling (pbrt-v4, Mitsuba); pbrt-v3 does not.
    HairSample<T> Sample(const Vec3<T>& wo, T u_lobe, T u_azimuth, T u_long, T u_cone,
                         bool abs_cos_tilted = true) const {
        return Sample(Prepare(wo), u_lobe, u_azimuth, u_long, u_cone, abs_cos_tilted);
    }
    HairSample<T> Sample(const Outgoing& o, T u_lobe, T u_azimuth, T u_long, T u_cone,
                         bool abs_cos_tilted = true) const {
        using std::abs;
        using std::atan2;
        using std::cos;
        using std::exp;
        using std::log;
        using std::sin;
        const Geometry& g = o.g;
        int p = 0;
        for (; p < kPMax; ++p) {
            if (u_lobe < o.ap_pdf[size_t(p)]) break;
            u_lobe -= o.ap_pdf[size_t(p)];
        }
        T sin_op = p < kPMax ? o.sin_op[size_t(p)] : g.sin_theta_o;
        T cos_op = p < kPMax ? o.cos_op[size_t(p)] : g.cos_theta_o;
        if (abs_cos_tilted) cos_op = abs(cos_op);
        u_long = std::max(u_long, T(1e-5));  // e^(-2/v) may underflow: keep log finite
        T cos_theta = 1.0 + v_[size_t(p)] * log(u_long + (1.0 - u_long) * exp(-2.0 / v_[size_t(p)]));
        cos_theta = Clamp(cos_theta, -1.0, 1.0);
        T sin_theta = SafeSqrt(T(1) - cos_theta * cos_theta);
        T cos_phi = cos(2.0 * kPi * u_cone);
        T sin_theta_i = Clamp(-cos_theta * sin_op + sin_theta * cos_phi * cos_op, -1.0, 1.0);
        T cos_theta_i = SafeSqrt(T(1) - sin_theta_i * sin_theta_i);
        T dphi;
        if (p < kPMax) {
            dphi = hair_detail::Phi(p, gamma_o_, g.gamma_t) + SampleTrimmedLogistic(u_azimuth);
        } else {
            dphi = 2.0 * kPi * u_azimuth;
        }
        T phi_i = g.phi_o + dphi;
        HairSample<T> out;
        out.wi = Vec3<T>(sin_theta_i, cos_theta_i * cos(phi_i), cos_theta_i * sin(phi_i));
        out.lobe = p;
        // Value and pdf of the whole mixture at wi; f divides by |wi.z| like Eval.
        out.f = EvalProjectedWithPdf(o, out.wi, out.pdf);
        T c = abs(out.wi.z);
        if (Value(c) > 0) out.f = out.f / c;
        return out;
    }

    /// pbrt-v3's Sample_f: a 2-D sample, each number demuxed into two (section 4 table).
    HairSample<T> SamplePbrtV3(const Vec3<T>& wo, float u0, float u1) const {
        auto a = DemuxFloat(u0), b = DemuxFloat(u1);
        return Sample(wo, T(a[0]), T(a[1]), T(b[0]), T(b[1]), /*abs_cos_tilted=*/false);
    }

    const T& h() const { return h_; }
    const T& s() const { return s_; }
    const T& v(int p) const { return v_[size_t(p)]; }

private:
    // Inverts the CDF of the logistic of scale s_ trimmed to [-pi, pi]; 1 / trim_ is its mass.
    T SampleTrimmedLogistic(const T& u) const {
        using std::log;
        T x = -s_ * log(1.0 / (u / trim_ + hair_detail::LogisticCdf(T(-kPi), s_)) - 1.0);
        return Clamp(x, -kPi, kPi);
    }

    Geometry ComputeGeometry(const Vec3<T>& wo) const {
        using std::atan2;
        using std::exp;
        using std::sqrt;
        Geometry g;
        g.sin_theta_o = Clamp(wo.x, -1.0, 1.0);
        g.cos_theta_o = SafeSqrt(T(1) - g.sin_theta_o * g.sin_theta_o);
        g.phi_o = atan2(wo.z, wo.y);
        T sin_theta_t = g.sin_theta_o / eta_;
        g.cos_theta_t = SafeSqrt(T(1) - sin_theta_t * sin_theta_t);
        // eta' = sqrt(eta^2 - sin^2 theta_o) / cos theta_o is infinite for wo along the fibre:
        // then sin gamma_t = h / eta' = 0 (NVIDIA/MDL-SDK#6).
        T sin_gamma_t(0);
        if (Value(g.cos_theta_o) > 1e-12) {
            T eta_p = SafeSqrt(eta_ * eta_ - g.sin_theta_o * g.sin_theta_o) / g.cos_theta_o;
            sin_gamma_t = h_ / eta_p;
        }
        sin_gamma_t = Clamp(sin_gamma_t, -1.0, 1.0);
        g.cos_gamma_t = SafeSqrt(T(1) - sin_gamma_t * sin_gamma_t);
        g.gamma_t = SafeASin(sin_gamma_t);
        // In-fibre path length 2 cos(gamma_t) / cos(theta_t) for unit radius; cos(theta_t) >=
        // sqrt(1 - 1/eta^2) > 0 for eta > 1, and the guard keeps eta = 1 finite.
        T path = Value(g.cos_theta_t) > 1e-12 ? 2.0 * g.cos_gamma_t / g.cos_theta_t : T(0);
        g.transmittance = Rgb<T>(exp(-sigma_a_.x * path), exp(-sigma_a_.y * path), exp(-sigma_a_.z * path));
        return g;
    }

    // Attenuation A_p (section 3.3).
    std::array<Rgb<T>, kPMax + 1> Ap(const Geometry& g) const {
        T cos_gamma_o = SafeSqrt(T(1) - h_ * h_);
        T f = FrDielectric(g.cos_theta_o * cos_gamma_o, T(1), eta_);
        const Rgb<T>& tr = g.transmittance;
        std::array<Rgb<T>, kPMax + 1> ap;
        ap[0] = Rgb<T>(f, f, f);
        ap[1] = tr * ((1.0 - f) * (1.0 - f));
        ap[2] = Mul(ap[1], tr) * f;
        for (int c = 0; c < 3; ++c) {
            // 1 - T f = 0 at h = +-1 or wo along the fibre with sigma_a = 0: residual is 0 there.
            T denom = 1.0 - tr[size_t(c)] * f;
            ap[3][size_t(c)] = Value(denom) > 0 ? ap[2][size_t(c)] * f * tr[size_t(c)] / denom : T(0);
        }
        return ap;
    }

    static std::array<T, kPMax + 1> ApPdf(const std::array<Rgb<T>, kPMax + 1>& ap) {
        std::array<T, kPMax + 1> pdf;
        T sum(0);
        for (int p = 0; p <= kPMax; ++p) {
            pdf[size_t(p)] = Luminance(ap[size_t(p)]);
            sum += pdf[size_t(p)];
        }
        for (auto& x : pdf) x = Value(sum) > 0 ? x / sum : T(0.25);
        return pdf;
    }

    // Tilted theta_o for lobe p (section 3.5); p = 3 is untilted.
    void Tilt(int p, const Geometry& g, T& sin_op, T& cos_op) const {
        const T &so = g.sin_theta_o, &co = g.cos_theta_o;
        switch (p) {
            case 0:
                sin_op = so * cos2k_alpha_[1] - co * sin2k_alpha_[1];
                cos_op = co * cos2k_alpha_[1] + so * sin2k_alpha_[1];
                break;
            case 1:
                sin_op = so * cos2k_alpha_[0] + co * sin2k_alpha_[0];
                cos_op = co * cos2k_alpha_[0] - so * sin2k_alpha_[0];
                break;
            case 2:
                sin_op = so * cos2k_alpha_[2] + co * sin2k_alpha_[2];
                cos_op = co * cos2k_alpha_[2] - so * sin2k_alpha_[2];
                break;
            default: sin_op = so; cos_op = co;
        }
    }

    // Calls visit(p, Mp * Np) for each lobe (Np = 1/2pi for the residual).
    template <typename Visit>
    void Lobes(const Vec3<T>& wi, const Outgoing& o, Visit&& visit) const {
        using std::abs;
        using std::atan2;
        T sin_theta_i = Clamp(wi.x, -1.0, 1.0);
        T cos_theta_i = SafeSqrt(T(1) - sin_theta_i * sin_theta_i);
        T phi = atan2(wi.z, wi.y) - o.g.phi_o;
        for (int p = 0; p < kPMax; ++p) {
            T cos_op = abs(o.cos_op[size_t(p)]);
            visit(p,
                  hair_detail::Mp(cos_theta_i, cos_op, sin_theta_i, o.sin_op[size_t(p)], v_[size_t(p)],
                                  mp_norm_[size_t(p)]) *
                      hair_detail::Np(phi, p, s_, gamma_o_, o.g.gamma_t, trim_));
        }
        visit(kPMax,
              hair_detail::Mp(cos_theta_i, o.g.cos_theta_o, sin_theta_i, o.g.sin_theta_o, v_[kPMax], mp_norm_[kPMax]) *
                  (1.0 / (2.0 * kPi)));
    }

    T h_, eta_;
    Rgb<T> sigma_a_;
    T gamma_o_, s_, trim_;
    std::array<T, kPMax + 1> v_, mp_norm_;
    std::array<T, 3> sin2k_alpha_, cos2k_alpha_;
};

/// sigma_a from eumelanin and pheomelanin concentrations (section 5).
template <typename T>
Rgb<T> SigmaAFromConcentration(const T& eumelanin, const T& pheomelanin) {
    return Rgb<T>(eumelanin * 0.419 + pheomelanin * 0.187, eumelanin * 0.697 + pheomelanin * 0.4,
                  eumelanin * 1.37 + pheomelanin * 1.05);
}

/// sigma_a that gives roughly reflectance `c` (per channel, clamped to [1e-4, 1]) at beta_n.
template <typename T>
Rgb<T> SigmaAFromReflectance(const Rgb<T>& c, const T& beta_n) {
    using std::log;
    T bn2 = beta_n * beta_n, bn3 = bn2 * beta_n, bn4 = bn3 * beta_n, bn5 = bn4 * beta_n;
    T denom = 5.969 - 0.215 * beta_n + 2.532 * bn2 - 10.73 * bn3 + 5.574 * bn4 + 0.245 * bn5;
    Rgb<T> out;
    for (size_t i = 0; i < 3; ++i) {
        T ln = log(Clamp(c[i], 1e-4, 1.0)) / denom;
        out[i] = ln * ln;
    }
    return out;
}

}  // namespace groomlight::bsdf
