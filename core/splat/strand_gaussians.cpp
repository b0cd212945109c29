#include "core/splat/strand_gaussians.h"

#include <algorithm>
#include <cmath>

namespace groomlight::splat {

namespace {

// Point at arc length `target` along a polyline with cumulative lengths `cum`.
Vec3d PointAt(const std::vector<Vec3d>& pts, const std::vector<double>& cum, double target) {
    size_t i = size_t(std::upper_bound(cum.begin(), cum.end(), target) - cum.begin());
    i = std::clamp<size_t>(i, 1, pts.size() - 1);
    double len = cum[i] - cum[i - 1];
    double t = len > 0 ? std::clamp((target - cum[i - 1]) / len, 0.0, 1.0) : 0.0;
    return pts[i - 1] * (1 - t) + pts[i] * t;
}

}  // namespace

StrandGaussians BuildStrandGaussians(const geometry::StrandSet& strands, double radius,
                                     const StrandGaussianOptions& options) {
    StrandGaussians out;
    size_t n = strands.num_strands();
    double fraction = std::clamp(options.strand_fraction, 1e-6, 1.0);
    size_t count = std::max<size_t>(1, size_t(std::llround(fraction * double(n))));
    std::vector<uint32_t> chosen;
    if (count >= n) {
        for (uint32_t s = 0; s < n; ++s) chosen.push_back(s);
    } else {
        geometry::SubsampleStrands(strands, count, options.seed, &chosen);
        std::sort(chosen.begin(), chosen.end());
    }
    const double coverage = double(n) / double(chosen.size());
    const int segments = std::max(1, options.segments);
    std::vector<Vec3d> pts;
    std::vector<double> cum;
    for (uint32_t src : chosen) {
        pts.clear();
        cum.clear();
        for (uint32_t p = strands.offsets[src]; p < strands.offsets[src + 1]; ++p)
            pts.push_back(Vec3d(strands.points[p]) * strands.scale_to_meters);
        if (pts.size() < 2) continue;
        cum.push_back(0);
        for (size_t i = 1; i < pts.size(); ++i) cum.push_back(cum.back() + Length(pts[i] - pts[i - 1]));
        double total = cum.back();
        if (!(total > 0)) continue;
        double r = radius;
        if (!strands.radius.empty()) r = double(strands.radius[strands.offsets[src]]) * strands.scale_to_meters;
        uint32_t strand_index = uint32_t(out.source_strand.size());
        for (int k = 0; k < segments; ++k) {
            Vec3d a = PointAt(pts, cum, total * k / segments), b = PointAt(pts, cum, total * (k + 1) / segments);
            Vec3d d = b - a;
            double len = Length(d);
            if (!(len > 0)) continue;
            Gaussian3D g;
            g.mean = Vec3f((a + b) * 0.5);
            g.axis = Vec3f(d / len);
            g.sigma_long = float(0.5 * len);
            g.sigma_radial = float(2 * r / std::sqrt(2 * M_PI) * coverage);
            g.sigma_radial = std::min(g.sigma_radial, g.sigma_long);
            g.strand = strand_index;
            g.s = float((k + 0.5) / segments);
            out.gaussians.push_back(g);
        }
        out.source_strand.push_back(src);
        out.strand_begin.push_back(uint32_t(out.gaussians.size()));
    }
    return out;
}

}  // namespace groomlight::splat
