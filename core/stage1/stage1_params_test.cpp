#include "core/stage1/stage1_params.h"

#include <cmath>

#include <gtest/gtest.h>

namespace groomlight::stage1 {
namespace {

// Every registry map inverts, stays in its range and has the derivative finite differences give.
TEST(ParamRegistry, MapsInvertStayInRangeAndDifferentiate) {
    for (ParamId id : {ParamId::kBetaM, ParamId::kBetaN, ParamId::kAlpha, ParamId::kEta, ParamId::kSigmaA,
                       ParamId::kRotation, ParamId::kGain, ParamId::kHeadAlbedo}) {
        const ParamInfo& info = InfoOf(id);
        const double bound = id == ParamId::kRotation ? 0.0873 : 0;  // 5 degrees, as a fit passes it
        // tanh saturates beyond a few bounds: raw values in units of the bound there.
        const double unit = info.reparam == Reparam::kTanh ? (bound > 0 ? bound : info.hi) : 1.0;
        for (double r : {-3.0, -0.4, 0.0, 0.7, 2.5}) {
            const double raw = r * unit;
            const double x = ToPhysical(info, raw, bound);
            EXPECT_NEAR(ToRaw(info, x, bound), raw, 1e-9) << info.name << " at " << raw;
            if (info.reparam == Reparam::kSigmoid) {
                EXPECT_GT(x, info.lo);
                EXPECT_LT(x, info.hi);
            } else if (info.reparam == Reparam::kTanh) {
                EXPECT_LT(std::abs(x), bound > 0 ? bound : info.hi) << info.name;
            } else {
                EXPECT_GT(x, 0);
            }
            const double h = 1e-6 * unit;
            const double fd = (ToPhysical(info, raw + h, bound) - ToPhysical(info, raw - h, bound)) / (2 * h);
            EXPECT_NEAR(Jacobian(info, raw, bound), fd, 1e-5 * (1 + std::abs(fd))) << info.name << " at " << raw;
        }
    }
}

// The registry's slots are the vertex's derivative slots, each used once; gains have none.
TEST(ParamRegistry, SlotsCoverTheVertexOnce) {
    std::vector<int> used(kVertexSlots, 0);
    for (ParamId id :
         {ParamId::kBetaM, ParamId::kBetaN, ParamId::kAlpha, ParamId::kEta, ParamId::kSigmaA, ParamId::kRotation}) {
        const ParamInfo& info = InfoOf(id);
        ASSERT_GE(info.slot, 0) << info.name;
        for (int k = 0; k < info.width; ++k) ++used[size_t(info.slot + k)];
    }
    for (int n : used) EXPECT_EQ(n, 1);
    EXPECT_EQ(InfoOf(ParamId::kGain).slot, -1);
    // The globals are the first raw values, in registry order.
    for (int i = 0; i < Stage1Params::kGlobals; ++i) EXPECT_EQ(InfoOf(ParamId(i)).group, Group::kGlobal);
}

TEST(Stage1Params, GlobalsReadBackAndGroupsFollowTheLayout) {
    Stage1Params p({2, 3, 4}, {1, 2, 2}, 5, 5);
    p.Initialise(0.27, 0.41, 2.5, 1.57, {0.4, 0.7, 1.3});
    EXPECT_NEAR(p.beta_m(), 0.27, 1e-12);
    EXPECT_NEAR(p.beta_n(), 0.41, 1e-12);
    EXPECT_NEAR(p.alpha_degrees(), 2.5, 1e-12);
    EXPECT_NEAR(p.eta(), 1.57, 1e-12);
    EXPECT_NEAR(p.SigmaTexel(7, 2), 1.3, 1e-12);
    EXPECT_EQ(p.size(), 4u + 3 * 24 + 3 * 4 + 3 * 5 + 3);
    EXPECT_EQ(p.GroupOf(3), Group::kGlobal);
    EXPECT_EQ(p.GroupOf(4), Group::kSigma);
    EXPECT_EQ(p.GroupOf(p.rotation_offset()), Group::kRotation);
    EXPECT_EQ(p.GroupOf(p.head_offset() - 1), Group::kGain);
    EXPECT_EQ(p.GroupOf(p.size() - 1), Group::kHead);
    p.SetHeadAlbedo({0.45, 0.32, 0.26});  // set and read back through its sigmoid
    EXPECT_NEAR(p.HeadAlbedo().y, 0.32, 1e-12);
    for (int i = 0; i < Stage1Params::kGlobals; ++i) {
        Stage1Params a = p, b = p;
        a.raw()[size_t(i)] += 1e-6;
        b.raw()[size_t(i)] -= 1e-6;
        EXPECT_NEAR(p.GlobalJacobian(i), (a.Global(i) - b.Global(i)) / 2e-6, 1e-6);
    }
}

}  // namespace
}  // namespace groomlight::stage1
