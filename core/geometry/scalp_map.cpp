#include "core/geometry/scalp_map.h"

#include <algorithm>
#include <cmath>

#include "core/base/strings.h"

namespace groomlight::geometry {
namespace {

Vec2f UvAt(const HeadMesh& mesh, const ClosestPoint& cp) {
    const auto& tri = mesh.triangles[cp.triangle];
    const Vec2f &a = mesh.uvs[tri[0]], &b = mesh.uvs[tri[1]], &c = mesh.uvs[tri[2]];
    float b0 = 1.f - cp.b1 - cp.b2;
    return {b0 * a.x + cp.b1 * b.x + cp.b2 * c.x, b0 * a.y + cp.b1 * b.y + cp.b2 * c.y};
}

// Least-squares sphere through points: |p|^2 = 2 c.p + (r^2 - |c|^2), solved by 4x4 normal
// equations (Gaussian elimination with partial pivoting).
bool FitSphereCentre(const std::vector<Vec3f>& pts, Vec3f& centre) {
    double A[4][5] = {};
    for (const Vec3f& p : pts) {
        double row[4] = {2.0 * p.x, 2.0 * p.y, 2.0 * p.z, 1.0};
        double rhs = double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z;
        for (int i = 0; i < 4; ++i) {
            for (int j = 0; j < 4; ++j) A[i][j] += row[i] * row[j];
            A[i][4] += row[i] * rhs;
        }
    }
    for (int col = 0; col < 4; ++col) {
        int piv = col;
        for (int r = col + 1; r < 4; ++r)
            if (std::abs(A[r][col]) > std::abs(A[piv][col])) piv = r;
        if (std::abs(A[piv][col]) < 1e-18) return false;
        for (int k = 0; k < 5; ++k) std::swap(A[col][k], A[piv][k]);
        for (int r = 0; r < 4; ++r) {
            if (r == col) continue;
            double f = A[r][col] / A[col][col];
            for (int k = col; k < 5; ++k) A[r][k] -= f * A[col][k];
        }
    }
    centre = Vec3f(float(A[0][4] / A[0][0]), float(A[1][4] / A[1][1]), float(A[2][4] / A[2][2]));
    return IsFinite(centre);
}

// Fraction of roots whose nearest root neighbour jumps in UV by far more than the typical
// UV-per-metre ratio: a seam running through the scalp.
double SeamFraction(const std::vector<Vec3f>& roots, const std::vector<Vec2f>& uv) {
    size_t n = roots.size();
    if (n < 3) return 0;
    std::vector<double> ratio;
    std::vector<size_t> nearest(n, 0);
    for (size_t i = 0; i < n; ++i) {
        float best = INFINITY;
        for (size_t j = 0; j < n; ++j) {
            if (i == j) continue;
            float d = LengthSquared(roots[i] - roots[j]);
            if (d < best && d > 0) {
                best = d;
                nearest[i] = j;
            }
        }
        double du = std::hypot(uv[i].x - uv[nearest[i]].x, uv[i].y - uv[nearest[i]].y);
        ratio.push_back(du / std::max(1e-9, double(std::sqrt(best))));
    }
    std::vector<double> sorted = ratio;
    std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
    double median = sorted[n / 2];
    size_t jumps = std::count_if(ratio.begin(), ratio.end(), [&](double r) { return r > 20 * median; });
    return double(jumps) / double(n);
}

// Lambert azimuthal equal-area radius of unit direction d about the pole:
// rho = 2 sin(theta/2) = sqrt(2 - 2 cos theta), in [0, 2].
float EqualAreaRadius(const Vec3f& d, const Vec3f& pole) {
    float cos_theta = std::clamp(Dot(d, pole), -1.f, 1.f);
    return std::sqrt(std::max(0.f, 2.f - 2.f * cos_theta));
}

}  // namespace

const char* ScalpMethodName(ScalpMethod m) { return m == ScalpMethod::kMeshUv ? "mesh_uv" : "equal_area"; }

StatusOr<ScalpMap> ScalpMap::Build(const StrandSet& strands, const HeadMesh* head, const ScalpMapOptions& options) {
    if (strands.num_strands() == 0) return absl::InvalidArgumentError("scalp map: no strands");
    std::vector<Vec3f> roots(strands.num_strands());
    for (size_t s = 0; s < roots.size(); ++s) roots[s] = strands.root(s);

    ScalpMap map;
    // Equal-area parameters are always computed: they are the fallback.
    Vec3f centre;
    if (head && !head->positions.empty()) {
        Vec3f lo(INFINITY, INFINITY, INFINITY), hi(-INFINITY, -INFINITY, -INFINITY);
        for (const Vec3f& p : head->positions) {
            lo = Min(lo, p);
            hi = Max(hi, p);
        }
        // Fit the sphere to the roots but fall back to the mesh centre when that fit fails.
        centre = (lo + hi) * 0.5f;
        Vec3f fitted;
        if (roots.size() >= 8 && FitSphereCentre(roots, fitted)) centre = fitted;
    } else if (roots.size() < 8 || !FitSphereCentre(roots, centre)) {
        Vec3f sum;
        for (const Vec3f& r : roots) sum += r;
        centre = sum / float(roots.size());
    }
    Vec3d mean_dir;
    for (const Vec3f& r : roots) {
        Vec3f d = r - centre;
        float len = Length(d);
        if (len > 0) mean_dir += Vec3d(d / len);
    }
    if (Length(mean_dir) < 1e-6) {
        return absl::InvalidArgumentError("scalp map: root directions cancel out; cannot pick a pole");
    }
    map.centre_ = centre;
    map.pole_ = Vec3f(Normalize(mean_dir));
    Vec3f helper = std::abs(map.pole_.x) < 0.9f ? Vec3f(1, 0, 0) : Vec3f(0, 1, 0);
    map.axis_u_ = Normalize(Cross(helper, map.pole_));
    map.axis_v_ = Cross(map.pole_, map.axis_u_);
    map.rho_max_ = 1e-6f;
    for (const Vec3f& r : roots) {
        map.rho_max_ = std::max(map.rho_max_, EqualAreaRadius(Normalize(r - centre), map.pole_));
    }
    map.rho_max_ *= 1.0001f;

    map.method_ = ScalpMethod::kEqualArea;
    map.reason_ = head ? "head mesh has no UVs" : "no head mesh";
    if (head && head->has_uvs() && options.method != ScalpMethod::kEqualArea) {
        std::vector<ClosestPoint> cps = ClosestPoints(*head, roots);
        std::vector<float> dist(cps.size());
        for (size_t i = 0; i < cps.size(); ++i) dist[i] = cps[i].distance;
        std::nth_element(dist.begin(), dist.begin() + dist.size() / 2, dist.end());
        float median = dist[dist.size() / 2];
        std::vector<Vec2f> uv(cps.size());
        for (size_t i = 0; i < cps.size(); ++i) uv[i] = UvAt(*head, cps[i]);
        double seams = SeamFraction(roots, uv);
        bool on_mesh = median <= options.max_median_root_distance;
        if (options.method == ScalpMethod::kMeshUv || (on_mesh && seams < 0.002)) {
            map.method_ = ScalpMethod::kMeshUv;
            map.reason_ = StrCat("roots lie on the UV-mapped head (median distance ", median * 1000,
                                 " mm, seam fraction ", seams, ")");
            map.mesh_copy_ = *head;
            Vec2f lo(INFINITY, INFINITY), hi(-INFINITY, -INFINITY);
            for (const Vec2f& t : uv) {
                lo = {std::min(lo.x, t.x), std::min(lo.y, t.y)};
                hi = {std::max(hi.x, t.x), std::max(hi.y, t.y)};
            }
            map.uv_min_ = lo;
            map.uv_scale_ = {1.f / std::max(1e-6f, hi.x - lo.x), 1.f / std::max(1e-6f, hi.y - lo.y)};
            map.root_uv_.resize(uv.size());
            for (size_t i = 0; i < uv.size(); ++i) map.root_uv_[i] = map.NormalizeUv(uv[i]);
            return map;
        }
        map.reason_ = on_mesh ? StrCat("head UVs have a seam between neighbouring roots (", seams * 100, "% of roots)")
                              : StrCat("roots are ", median * 1000, " mm from the head mesh (median)");
    }
    map.root_uv_.resize(roots.size());
    for (size_t i = 0; i < roots.size(); ++i) map.root_uv_[i] = map.EqualArea(roots[i]);
    return map;
}

Vec2f ScalpMap::NormalizeUv(Vec2f uv) const {
    return {std::clamp((uv.x - uv_min_.x) * uv_scale_.x, 0.f, 1.f),
            std::clamp((uv.y - uv_min_.y) * uv_scale_.y, 0.f, 1.f)};
}

Vec2f ScalpMap::EqualArea(const Vec3f& root) const {
    Vec3f d = root - centre_;
    float len = Length(d);
    if (!(len > 0)) return {0.5f, 0.5f};
    d = d / len;
    float rho = EqualAreaRadius(d, pole_);
    float a = Dot(d, axis_u_), b = Dot(d, axis_v_);
    float planar = std::sqrt(a * a + b * b);
    float x = planar > 0 ? rho * a / planar : 0.f, y = planar > 0 ? rho * b / planar : 0.f;
    return {std::clamp(0.5f + 0.5f * x / rho_max_, 0.f, 1.f), std::clamp(0.5f + 0.5f * y / rho_max_, 0.f, 1.f)};
}

std::vector<Vec2f> ScalpMap::MapRoots(const std::vector<Vec3f>& roots) const {
    std::vector<Vec2f> uv(roots.size());
    if (method_ == ScalpMethod::kMeshUv) {
        std::vector<ClosestPoint> cps = ClosestPoints(mesh_copy_, roots);
        for (size_t i = 0; i < cps.size(); ++i) uv[i] = NormalizeUv(UvAt(mesh_copy_, cps[i]));
    } else {
        for (size_t i = 0; i < roots.size(); ++i) uv[i] = EqualArea(roots[i]);
    }
    return uv;
}

Vec2f ScalpMap::MapRoot(const Vec3f& root) const { return MapRoots({root})[0]; }

std::vector<Vec3f> ScalpMap::MapPoints(const StrandSet& strands) const {
    std::vector<float> w = NormalizedArcLength(strands);
    std::vector<Vec3f> r(strands.num_strands());
    for (size_t s = 0; s < r.size(); ++s) r[s] = strands.root(s);
    std::vector<Vec2f> roots = MapRoots(r);
    std::vector<Vec3f> out(strands.num_points());
    for (size_t s = 0; s < strands.num_strands(); ++s) {
        for (uint32_t k = strands.offsets[s]; k < strands.offsets[s + 1]; ++k)
            out[k] = Vec3f(roots[s].x, roots[s].y, w[k]);
    }
    return out;
}

}  // namespace groomlight::geometry
