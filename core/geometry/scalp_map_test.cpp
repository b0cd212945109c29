#include "core/geometry/scalp_map.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "core/base/rng.h"
#include "core/geometry/strand_io.h"

namespace groomlight::geometry {
namespace {

const std::filesystem::path kData = GROOMLIGHT_SHARED_DATA;

// For each root: its nearest root neighbour. Returns the 99th percentile of the UV distance
// between neighbours and the median world distance.
std::pair<double, double> NeighbourUvSpread(const std::vector<Vec3f>& roots, const std::vector<Vec2f>& uv) {
    std::vector<double> duv, dworld;
    for (size_t i = 0; i < roots.size(); ++i) {
        float best = INFINITY;
        size_t j_best = i;
        for (size_t j = 0; j < roots.size(); ++j) {
            float d = LengthSquared(roots[i] - roots[j]);
            if (j != i && d < best && d > 0) {
                best = d;
                j_best = j;
            }
        }
        duv.push_back(std::hypot(uv[i].x - uv[j_best].x, uv[i].y - uv[j_best].y));
        dworld.push_back(std::sqrt(best));
    }
    std::sort(duv.begin(), duv.end());
    std::sort(dworld.begin(), dworld.end());
    return {duv[duv.size() * 99 / 100], dworld[dworld.size() / 2]};
}

TEST(ScalpMap, SintelRootsMapContinuously) {
    auto strands = ReadStrands(kData / "sintel/sintel_hair_16pt.tfx");
    ASSERT_TRUE(strands.ok());
    auto head = ReadHeadMesh(kData / "sintel/head.obj");
    ASSERT_TRUE(head.ok()) << head.status();
    EXPECT_EQ(head->positions.size() > 3000, true);
    EXPECT_EQ(head->triangles.size(), 5952u);
    EXPECT_TRUE(head->has_uvs());
    auto map = ScalpMap::Build(*strands, &*head);
    ASSERT_TRUE(map.ok()) << map.status();
    std::cout << "scalp method " << ScalpMethodName(map->method()) << ": " << map->reason() << "\n";
    const auto& uv = map->root_coordinates();
    ASSERT_EQ(uv.size(), 11400u);
    std::vector<Vec3f> roots;
    for (size_t s = 0; s < strands->num_strands(); ++s) roots.push_back(strands->root(s));
    Vec2f lo(1, 1), hi(0, 0);
    for (const Vec2f& t : uv) {
        ASSERT_TRUE(t.x >= 0 && t.x <= 1 && t.y >= 0 && t.y <= 1);
        lo = {std::min(lo.x, t.x), std::min(lo.y, t.y)};
        hi = {std::max(hi.x, t.x), std::max(hi.y, t.y)};
    }
    // The roots spread over the square rather than collapsing to a point.
    EXPECT_GT(hi.x - lo.x, 0.5f);
    EXPECT_GT(hi.y - lo.y, 0.5f);
    auto [p99_uv, median_world] = NeighbourUvSpread(roots, uv);
    // Roots a few mm apart on a ~0.25 m scalp: 99% of nearest neighbours within 0.05 in UV.
    EXPECT_LT(p99_uv, 0.05) << "median neighbour distance " << median_world << " m";
}

TEST(ScalpMap, EqualAreaWithoutMeshIsContinuousAndConsistent) {
    auto strands = ReadStrands(kData / "sintel_lite/sintel_lite_hair.tfx");
    ASSERT_TRUE(strands.ok());
    auto map = ScalpMap::Build(*strands, nullptr);
    ASSERT_TRUE(map.ok()) << map.status();
    EXPECT_EQ(map->method(), ScalpMethod::kEqualArea);
    std::vector<Vec3f> roots;
    for (size_t s = 0; s < strands->num_strands(); ++s) roots.push_back(strands->root(s));
    auto [p99_uv, median_world] = NeighbourUvSpread(roots, map->root_coordinates());
    EXPECT_LT(p99_uv, 0.12);
    // Mapping a root again gives the same coordinate; (u,v,w) has w from root 0 to tip 1.
    Vec2f again = map->MapRoot(roots[17]);
    EXPECT_FLOAT_EQ(again.x, map->root_coordinates()[17].x);
    std::vector<Vec3f> uvw = map->MapPoints(*strands);
    EXPECT_FLOAT_EQ(uvw[0].z, 0.f);
    EXPECT_FLOAT_EQ(uvw[31].z, 1.f);
    EXPECT_FLOAT_EQ(uvw[31].x, uvw[0].x);
}

TEST(ScalpMap, EqualAreaOfSphereCapPreservesArea) {
    // Roots uniformly distributed on a spherical cap: equal-area => uniform density in the disk.
    StrandSet set;
    Pcg32 rng(3);
    for (int i = 0; i < 4000; ++i) {
        float z = 1.f - 0.5f * rng.NextFloat();  // cap cos(theta) in [0.5, 1]
        float phi = 6.2831853f * rng.NextFloat();
        float r = std::sqrt(1 - z * z);
        Vec3f p(r * std::cos(phi), r * std::sin(phi), z);
        set.AddStrand({p, p * 1.1f});
    }
    ScalpMapOptions opt;
    auto map = ScalpMap::Build(set, nullptr, opt);
    ASSERT_TRUE(map.ok());
    // Fraction inside half the max radius in the plane should be ~1/4 of the disk area.
    int inside = 0;
    for (const Vec2f& t : map->root_coordinates()) {
        float dx = t.x - 0.5f, dy = t.y - 0.5f;
        inside += (dx * dx + dy * dy) < 0.25f * 0.25f;
    }
    EXPECT_NEAR(inside / 4000.0, 0.25, 0.03);
}

}  // namespace
}  // namespace groomlight::geometry
