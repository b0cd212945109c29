#include "core/metrics/flip.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/base/strings.h"
#include "core/metrics/display.h"
#include "core/metrics/filter.h"

namespace groomlight::metrics {
namespace {

using Vec = std::array<double, 3>;

// Linear sRGB (D65) to XYZ, and the white point FLIP normalises by.
constexpr double kRgbToXyz[3][3] = {{10135552.0 / 24577794, 8788810.0 / 24577794, 4435075.0 / 24577794},
                                    {2613072.0 / 12288897, 8788810.0 / 12288897, 887015.0 / 12288897},
                                    {1425312.0 / 73733382, 8788810.0 / 73733382, 70074185.0 / 73733382}};
constexpr Vec kWhite = {0.950428545, 1.0, 1.088900371};
constexpr double kQc = 0.7, kQf = 0.5, kPc = 0.4, kPt = 0.95;

Vec Mul(const double m[3][3], const Vec& v) {
    return {m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2], m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2]};
}

struct XyzToRgb {
    double m[3][3];
    XyzToRgb() {  // the inverse of kRgbToXyz by cofactors
        const auto& a = kRgbToXyz;
        double det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
            a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) {
                int r0 = (j + 1) % 3, r1 = (j + 2) % 3, c0 = (i + 1) % 3, c1 = (i + 2) % 3;
                m[i][j] = (a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0]) / det;
            }
    }
};
const XyzToRgb& Inverse() {
    static const XyzToRgb inv;
    return inv;
}

Vec XyzToYcxcz(const Vec& xyz) {
    double x = xyz[0] / kWhite[0], y = xyz[1] / kWhite[1], z = xyz[2] / kWhite[2];
    return {116 * y - 16, 500 * (x - y), 200 * (y - z)};
}
Vec YcxczToXyz(const Vec& v) {
    double y = (v[0] + 16) / 116;
    return {(v[1] / 500 + y) * kWhite[0], y * kWhite[1], (y - v[2] / 200) * kWhite[2]};
}

// CIELAB of linear RGB, with the Hunt effect (chroma scaled by lightness / 100).
Vec HuntLab(const Vec& rgb) {
    Vec xyz = Mul(kRgbToXyz, rgb);
    constexpr double d = 6.0 / 29;
    auto f = [&](double t) { return t > d * d * d ? std::cbrt(t) : t / (3 * d * d) + 4.0 / 29; };
    double fx = f(xyz[0] / kWhite[0]), fy = f(xyz[1] / kWhite[1]), fz = f(xyz[2] / kWhite[2]);
    double l = 116 * fy - 16;
    return {l, 0.01 * l * 500 * (fx - fy), 0.01 * l * 200 * (fy - fz)};
}

double HyAb(const Vec& p, const Vec& q) { return std::abs(p[0] - q[0]) + std::hypot(p[1] - q[1], p[2] - q[2]); }

// The contrast sensitivity filter of one YCxCz channel: a sum of Gaussians a sqrt(pi / b)
// exp(-pi^2 r^2 / b) (r in degrees), the 2D kernel normalised to sum 1. Each term is separable.
Plane CsfFilter(const Plane& in, const std::vector<std::array<double, 2>>& terms, double ppd, int radius) {
    std::vector<std::vector<double>> kernels;
    std::vector<double> weights;
    double total = 0;
    for (const auto& [a, b] : terms) {
        std::vector<double> k(size_t(2 * radius + 1));
        double s = 0;
        for (int i = -radius; i <= radius; ++i) {
            double x = i / ppd;
            s += k[size_t(i + radius)] = std::exp(-M_PI * M_PI * x * x / b);
        }
        for (double& w : k) w /= s;
        kernels.push_back(k);
        weights.push_back(a * std::sqrt(M_PI / b) * s * s);
        total += weights.back();
    }
    Plane out(in.width, in.height);
    for (size_t t = 0; t < kernels.size(); ++t) {
        Plane f = ConvolveSeparable(in, kernels[t], kernels[t]);
        for (size_t i = 0; i < out.v.size(); ++i) out.v[i] += weights[t] / total * f.v[i];
    }
    return out;
}

// A derivative kernel with its positive weights normalised to +1 and its negative ones to -1.
std::vector<double> SignNormalised(std::vector<double> k) {
    double pos = 0, neg = 0;
    for (double w : k) (w > 0 ? pos : neg) += w;
    for (double& w : k) w = w > 0 ? w / pos : (w < 0 ? w / -neg : 0.0);
    return k;
}

struct Features {
    Plane edge, point;
};
Features LuminanceFeatures(const Plane& y, double ppd) {
    const double sigma = 0.5 * 0.082 * ppd;
    const int radius = int(std::ceil(3 * sigma));
    std::vector<double> g = GaussianKernel(sigma, radius), d1(g.size()), d2(g.size());
    for (int i = -radius; i <= radius; ++i) {
        double x = i;
        d1[size_t(i + radius)] = -x * g[size_t(i + radius)];
        d2[size_t(i + radius)] = (x * x / (sigma * sigma) - 1) * g[size_t(i + radius)];
    }
    d1 = SignNormalised(d1);
    d2 = SignNormalised(d2);
    Plane ex = ConvolveSeparable(y, d1, g), ey = ConvolveSeparable(y, g, d1);
    Plane px = ConvolveSeparable(y, d2, g), py = ConvolveSeparable(y, g, d2);
    Features f{Plane(y.width, y.height), Plane(y.width, y.height)};
    for (size_t i = 0; i < y.v.size(); ++i) {
        f.edge.v[i] = std::hypot(ex.v[i], ey.v[i]);
        f.point.v[i] = std::hypot(px.v[i], py.v[i]);
    }
    return f;
}

struct Prepared {
    std::array<Plane, 3> filtered;  ///< CSF-filtered YCxCz
    Plane luminance;  ///< unfiltered Y', normalised to [0, 1]
};
Prepared Prepare(const capture::Image& srgb, double ppd, int radius) {
    const int w = srgb.width, h = srgb.height;
    std::array<Plane, 3> ycc{Plane(w, h), Plane(w, h), Plane(w, h)};
    Prepared p{{Plane(w, h), Plane(w, h), Plane(w, h)}, Plane(w, h)};
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            Vec rgb;
            for (int c = 0; c < 3; ++c) rgb[size_t(c)] = capture::SrgbToLinear(std::clamp(srgb.at(x, y, c), 0.f, 1.f));
            Vec v = XyzToYcxcz(Mul(kRgbToXyz, rgb));
            for (size_t c = 0; c < 3; ++c) ycc[c].at(x, y) = v[c];
            p.luminance.at(x, y) = (v[0] + 16) / 116;
        }
    p.filtered[0] = CsfFilter(ycc[0], {{1.0, 0.0047}}, ppd, radius);
    p.filtered[1] = CsfFilter(ycc[1], {{1.0, 0.0053}}, ppd, radius);
    p.filtered[2] = CsfFilter(ycc[2], {{34.1, 0.04}, {13.5, 0.025}}, ppd, radius);
    return p;
}

Vec FilteredLab(const Prepared& p, size_t i) {
    Vec rgb = Mul(Inverse().m, YcxczToXyz({p.filtered[0].v[i], p.filtered[1].v[i], p.filtered[2].v[i]}));
    for (double& c : rgb) c = std::clamp(c, 0.0, 1.0);
    return HuntLab(rgb);
}

}  // namespace

StatusOr<capture::Image> FlipErrorMap(const capture::Image& reference, const capture::Image& test,
                                      const FlipOptions& options) {
    GROOMLIGHT_RETURN_IF_ERROR(CheckComparable(reference, test, {}, "flip"));
    const double ppd = options.pixels_per_degree;
    if (!(ppd > 0)) return absl::InvalidArgumentError("flip: pixels_per_degree must be positive");
    const int radius = int(std::ceil(3 * std::sqrt(0.04 / (2 * M_PI * M_PI)) * ppd));
    Prepared r = Prepare(reference, ppd, radius), t = Prepare(test, ppd, radius);
    Features fr = LuminanceFeatures(r.luminance, ppd), ft = LuminanceFeatures(t.luminance, ppd);
    const double cmax = std::pow(HyAb(HuntLab({0, 1, 0}), HuntLab({0, 0, 1})), kQc), pccmax = kPc * cmax;
    capture::Image out(reference.width, reference.height, 1);
    for (size_t i = 0; i < out.pixels.size(); ++i) {
        double d = std::pow(HyAb(FilteredLab(r, i), FilteredLab(t, i)), kQc);
        double colour = d < pccmax ? d * kPt / pccmax : kPt + (d - pccmax) / (cmax - pccmax) * (1 - kPt);
        double feature = std::pow(
            std::max(std::abs(fr.edge.v[i] - ft.edge.v[i]), std::abs(fr.point.v[i] - ft.point.v[i])) / std::sqrt(2.0),
            kQf);
        out.pixels[i] = float(std::pow(colour, 1 - feature));
    }
    return out;
}

StatusOr<double> MaskedFlip(const capture::Image& reference, const capture::Image& test, const capture::Image& mask,
                            const FlipOptions& options) {
    GROOMLIGHT_RETURN_IF_ERROR(CheckComparable(reference, test, mask, "flip"));
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image map, FlipErrorMap(reference, test, options));
    double sum = 0;
    size_t n = 0;
    for (int y = 0; y < map.height; ++y)
        for (int x = 0; x < map.width; ++x)
            if (Masked(mask, x, y)) {
                sum += map.at(x, y, 0);
                ++n;
            }
    return sum / double(n);
}

}  // namespace groomlight::metrics
