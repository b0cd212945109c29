#include "core/geometry/strands.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/base/strings.h"
#include "core/base/rng.h"

namespace groomlight::geometry {

void StrandSet::AddStrand(const std::vector<Vec3f>& pts, const std::vector<float>* radii,
                          const std::vector<Vec3f>* colors) {
    points.insert(points.end(), pts.begin(), pts.end());
    if (radii) radius.insert(radius.end(), radii->begin(), radii->end());
    if (colors) color.insert(color.end(), colors->begin(), colors->end());
    offsets.push_back(static_cast<uint32_t>(points.size()));
}

Status StrandSet::Validate(std::string_view label) const {
    if (offsets.empty() || offsets.front() != 0) {
        return absl::InvalidArgumentError(StrCat(label, ": offsets must start at 0"));
    }
    if (offsets.back() != points.size()) {
        return absl::InvalidArgumentError(
            StrCat(label, ": offsets end at ", offsets.back(), " but there are ", points.size(), " points"));
    }
    for (size_t i = 0; i + 1 < offsets.size(); ++i) {
        if (offsets[i + 1] < offsets[i] + 2) {
            return absl::InvalidArgumentError(StrCat(label, ": strand ", i, " has fewer than 2 points"));
        }
    }
    if (!radius.empty() && radius.size() != points.size()) {
        return absl::InvalidArgumentError(
            StrCat(label, ": radius count ", radius.size(), " != point count ", points.size()));
    }
    if (!color.empty() && color.size() != points.size()) {
        return absl::InvalidArgumentError(
            StrCat(label, ": colour count ", color.size(), " != point count ", points.size()));
    }
    if (!strand_uv.empty() && strand_uv.size() != num_strands()) {
        return absl::InvalidArgumentError(StrCat(label, ": strand UV count ", strand_uv.size(), " != strand count"));
    }
    for (size_t i = 0; i < points.size(); ++i) {
        if (!IsFinite(points[i])) {
            return absl::InvalidArgumentError(StrCat(label, ": point ", i, " is not finite (NaN or Inf)"));
        }
    }
    for (size_t i = 0; i < radius.size(); ++i) {
        if (!std::isfinite(radius[i]) || radius[i] < 0) {
            return absl::InvalidArgumentError(StrCat(label, ": radius of point ", i, " is negative or not finite"));
        }
    }
    if (!(scale_to_meters > 0) || !std::isfinite(scale_to_meters)) {
        return absl::InvalidArgumentError(StrCat(label, ": scale_to_meters must be > 0"));
    }
    return Status();
}

double StrandLength(const StrandSet& set, size_t i) {
    double length = 0;
    for (uint32_t k = set.offsets[i] + 1; k < set.offsets[i + 1]; ++k) {
        length += Length(Vec3d(set.points[k] - set.points[k - 1]));
    }
    return length;
}

StrandStats ComputeStats(const StrandSet& set) {
    StrandStats stats;
    stats.strands = set.num_strands();
    stats.points = set.num_points();
    if (stats.strands == 0) return stats;
    stats.min_points = UINT32_MAX;
    stats.bbox_min = Vec3f(INFINITY, INFINITY, INFINITY);
    stats.bbox_max = Vec3f(-INFINITY, -INFINITY, -INFINITY);
    double total_length = 0;
    for (size_t i = 0; i < stats.strands; ++i) {
        stats.min_points = std::min(stats.min_points, set.strand_size(i));
        stats.max_points = std::max(stats.max_points, set.strand_size(i));
        total_length += StrandLength(set, i);
    }
    for (const Vec3f& p : set.points) {
        stats.bbox_min = Min(stats.bbox_min, p);
        stats.bbox_max = Max(stats.bbox_max, p);
    }
    stats.mean_length = total_length / static_cast<double>(stats.strands);
    return stats;
}

void ScaleStrands(StrandSet& set, double factor) {
    auto f = static_cast<float>(factor);
    for (Vec3f& p : set.points) p *= f;
    for (float& r : set.radius) r *= f;
    set.scale_to_meters /= factor;
}

StatusOr<StrandSet> ResampleStrands(const StrandSet& set, uint32_t n) {
    if (n < 2) return absl::InvalidArgumentError("resample: need at least 2 points per strand");
    StrandSet out;
    out.scale_to_meters = set.scale_to_meters;
    out.strand_uv = set.strand_uv;
    out.points.reserve(set.num_strands() * n);
    std::vector<double> cumulative;
    for (size_t s = 0; s < set.num_strands(); ++s) {
        uint32_t begin = set.offsets[s], count = set.strand_size(s);
        cumulative.assign(count, 0.0);
        for (uint32_t k = 1; k < count; ++k) {
            cumulative[k] = cumulative[k - 1] + Length(Vec3d(set.points[begin + k] - set.points[begin + k - 1]));
        }
        double total = cumulative.back();
        uint32_t seg = 0;
        for (uint32_t j = 0; j < n; ++j) {
            double target = total * j / (n - 1);
            while (seg + 2 < count && cumulative[seg + 1] < target) ++seg;
            double span = cumulative[seg + 1] - cumulative[seg];
            // Zero-length segments (duplicate points) interpolate to their start.
            float t = span > 0 ? static_cast<float>(std::clamp((target - cumulative[seg]) / span, 0.0, 1.0)) : 0.f;
            if (j == n - 1) {
                seg = count - 2;
                t = 1.f;
            }
            const Vec3f& a = set.points[begin + seg];
            const Vec3f& b = set.points[begin + seg + 1];
            out.points.push_back(a + (b - a) * t);
            if (!set.radius.empty()) {
                float ra = set.radius[begin + seg], rb = set.radius[begin + seg + 1];
                out.radius.push_back(ra + (rb - ra) * t);
            }
            if (!set.color.empty()) {
                const Vec3f& ca = set.color[begin + seg];
                const Vec3f& cb = set.color[begin + seg + 1];
                out.color.push_back(ca + (cb - ca) * t);
            }
        }
        out.offsets.push_back(static_cast<uint32_t>(out.points.size()));
    }
    return out;
}

StrandSet SubsampleStrands(const StrandSet& set, size_t count, uint64_t seed, std::vector<uint32_t>* chosen) {
    size_t total = set.num_strands();
    std::vector<uint32_t> index(total);
    std::iota(index.begin(), index.end(), 0u);
    if (count < total) {
        // Partial Fisher-Yates: the first `count` entries become a uniform random subset.
        Pcg32 rng(seed, 0x5ab5a3b1e5ULL);
        for (size_t i = 0; i < count; ++i) {
            size_t j = i + rng.NextBounded(static_cast<uint32_t>(total - i));
            std::swap(index[i], index[j]);
        }
        index.resize(count);
        std::sort(index.begin(), index.end());
    }
    StrandSet out;
    out.scale_to_meters = set.scale_to_meters;
    for (uint32_t s : index) {
        uint32_t b = set.offsets[s], e = set.offsets[s + 1];
        out.points.insert(out.points.end(), set.points.begin() + b, set.points.begin() + e);
        if (!set.radius.empty()) out.radius.insert(out.radius.end(), set.radius.begin() + b, set.radius.begin() + e);
        if (!set.color.empty()) out.color.insert(out.color.end(), set.color.begin() + b, set.color.begin() + e);
        if (!set.strand_uv.empty()) out.strand_uv.push_back(set.strand_uv[s]);
        out.offsets.push_back(static_cast<uint32_t>(out.points.size()));
    }
    if (chosen) *chosen = std::move(index);
    return out;
}

std::vector<float> NormalizedArcLength(const StrandSet& set) {
    std::vector<float> w(set.num_points(), 0.f);
    for (size_t s = 0; s < set.num_strands(); ++s) {
        uint32_t b = set.offsets[s], e = set.offsets[s + 1];
        double acc = 0;
        for (uint32_t k = b + 1; k < e; ++k) {
            acc += Length(Vec3d(set.points[k] - set.points[k - 1]));
            w[k] = static_cast<float>(acc);
        }
        if (acc > 0) {
            for (uint32_t k = b; k < e; ++k) w[k] = static_cast<float>(w[k] / acc);
        } else {
            for (uint32_t k = b; k < e; ++k) w[k] = float(k - b) / float(e - b - 1);
        }
    }
    return w;
}

}  // namespace groomlight::geometry
