#include "core/geometry/strands.h"

#include <gtest/gtest.h>

namespace groomlight::geometry {
namespace {

StrandSet TwoStrands() {
    StrandSet set;
    set.AddStrand({{0, 0, 0}, {1, 0, 0}, {3, 0, 0}});
    set.AddStrand({{0, 1, 0}, {0, 2, 0}});
    return set;
}

TEST(Strands, StatsOfKnownSet) {
    StrandStats st = ComputeStats(TwoStrands());
    EXPECT_EQ(st.strands, 2u);
    EXPECT_EQ(st.points, 5u);
    EXPECT_EQ(st.min_points, 2u);
    EXPECT_EQ(st.max_points, 3u);
    EXPECT_DOUBLE_EQ(st.mean_length, 2.0);  // (3 + 1) / 2
    EXPECT_EQ(st.bbox_min, Vec3f(0, 0, 0));
    EXPECT_EQ(st.bbox_max, Vec3f(3, 2, 0));
}

TEST(Strands, ResampleIsEquallySpacedInArcLength) {
    auto r = ResampleStrands(TwoStrands(), 4);
    ASSERT_TRUE(r.ok()) << r.status();
    ASSERT_EQ(r->num_points(), 8u);
    EXPECT_NEAR(r->points[1].x, 1.0f, 1e-6);
    EXPECT_NEAR(r->points[2].x, 2.0f, 1e-6);
    EXPECT_NEAR(r->points[3].x, 3.0f, 1e-6);
    EXPECT_NEAR(r->points[5].y, 1.0f + 1.0f / 3.0f, 1e-6);
    EXPECT_NEAR(StrandLength(*r, 0), 3.0, 1e-6);
    EXPECT_FALSE(ResampleStrands(TwoStrands(), 1).ok());
}

TEST(Strands, SubsampleDeterministicAndOrdered) {
    StrandSet big;
    for (int i = 0; i < 100; ++i) big.AddStrand({{float(i), 0, 0}, {float(i), 1, 0}});
    std::vector<uint32_t> a, b, c;
    SubsampleStrands(big, 10, 7, &a);
    SubsampleStrands(big, 10, 7, &b);
    SubsampleStrands(big, 10, 8, &c);
    EXPECT_EQ(a, b);
    EXPECT_NE(a, c);
    EXPECT_TRUE(std::is_sorted(a.begin(), a.end()));
    StrandSet sub = SubsampleStrands(big, 10, 7);
    ASSERT_EQ(sub.num_strands(), 10u);
    EXPECT_EQ(sub.root(3).x, float(a[3]));
    EXPECT_EQ(SubsampleStrands(big, 1000, 1).num_strands(), 100u);
}

TEST(Strands, ScaleKeepsPhysicalSize) {
    StrandSet set = TwoStrands();
    set.scale_to_meters = 0.01;  // centimetres
    ConvertToMeters(set);
    EXPECT_DOUBLE_EQ(set.scale_to_meters, 1.0);
    EXPECT_FLOAT_EQ(set.points[2].x, 0.03f);
}

TEST(Strands, NormalizedArcLength) {
    std::vector<float> w = NormalizedArcLength(TwoStrands());
    EXPECT_FLOAT_EQ(w[0], 0.f);
    EXPECT_NEAR(w[1], 1.f / 3.f, 1e-6);
    EXPECT_FLOAT_EQ(w[2], 1.f);
    EXPECT_FLOAT_EQ(w[4], 1.f);
}

TEST(Strands, ValidateRejectsNanAndShortStrands) {
    StrandSet set = TwoStrands();
    set.points[1].y = NAN;
    EXPECT_FALSE(set.Validate("x").ok());
    StrandSet one;
    one.AddStrand({{0, 0, 0}});
    EXPECT_FALSE(one.Validate("x").ok());
}

}  // namespace
}  // namespace groomlight::geometry
