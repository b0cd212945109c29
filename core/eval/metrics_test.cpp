#include "core/eval/metrics.h"

#include <cmath>

#include <gtest/gtest.h>

namespace groomlight::eval {
namespace {

TEST(Metrics, MaskedPsnrOfKnownError) {
    capture::Image a(4, 2, 3), b(4, 2, 3), mask(4, 2, 1);
    for (float& v : b.pixels) v = 0.1f;
    mask.at(0, 0, 0) = 1;
    mask.at(3, 1, 0) = 1;
    b.at(1, 0, 0) = 100;  // outside the mask: ignored
    auto e = CompareMasked(a, b, mask);
    ASSERT_TRUE(e.ok());
    EXPECT_EQ(e->pixels, 2u);
    EXPECT_NEAR(e->mse, 0.01, 1e-8);
    EXPECT_NEAR(e->psnr_db, 20.0, 1e-5);
    auto half_peak = CompareMasked(a, b, mask, 0.5);
    EXPECT_NEAR(half_peak->psnr_db, 20.0 - 20 * std::log10(2.0), 1e-5);
}

TEST(Metrics, RejectsMismatchedSizesAndEmptyMasks) {
    capture::Image a(4, 2, 3), b(4, 3, 3), mask(4, 2, 1);
    EXPECT_FALSE(CompareMasked(a, b, {}).ok());
    auto e = CompareMasked(a, a, mask);
    ASSERT_FALSE(e.ok());
    EXPECT_NE(e.status().message().find("no pixels"), std::string::npos);
    EXPECT_TRUE(std::isinf(CompareMasked(a, a, {})->psnr_db));
}

}  // namespace
}  // namespace groomlight::eval
