#include "core/metrics/metrics.h"
#include "core/metrics/display.h"
#include "core/metrics/flip.h"
#include "core/metrics/ssim.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace groomlight::metrics {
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

capture::Image Uniform(int w, int h, float r, float g, float b) {
    capture::Image im(w, h, 3);
    for (size_t i = 0; i < im.pixels.size(); i += 3) {
        im.pixels[i] = r;
        im.pixels[i + 1] = g;
        im.pixels[i + 2] = b;
    }
    return im;
}

capture::Image Noise(int w, int h, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    capture::Image im(w, h, 3);
    for (float& v : im.pixels) v = u(rng);
    return im;
}

TEST(Metrics, DisplayImageClampsThenEncodesSrgb) {
    capture::Image lin(5, 1, 4);
    float in[5] = {0.5f, 0.002f, 2.0f, -1.0f, std::nanf("")};
    for (int x = 0; x < 5; ++x) lin.at(x, 0, 0) = lin.at(x, 0, 1) = lin.at(x, 0, 2) = in[x];
    size_t bad = 0;
    capture::Image d = DisplayImage(lin, &bad);
    EXPECT_EQ(d.channels, 3);
    EXPECT_NEAR(d.at(0, 0, 0), 1.055 * std::pow(0.5, 1 / 2.4) - 0.055, 1e-6);  // 0.7354
    EXPECT_NEAR(d.at(1, 0, 1), 12.92 * 0.002, 1e-7);  // the linear toe
    EXPECT_NEAR(d.at(2, 0, 2), 1.f, 1e-6);
    EXPECT_EQ(d.at(3, 0, 0), 0.f);
    EXPECT_EQ(d.at(4, 0, 0), 0.f);
    EXPECT_EQ(bad, 3u);  // the NaN pixel's three channels
}

TEST(Ssim, UniformImagesGiveTheLuminanceTermAlone) {
    // No variance: SSIM = (2 a b + C1) / (a^2 + b^2 + C1), C1 = 1e-4.
    auto s = MaskedSsim(Uniform(16, 16, 0.2f, 0.2f, 0.2f), Uniform(16, 16, 0.6f, 0.6f, 0.6f), {});
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_NEAR(*s, (2 * 0.2 * 0.6 + 1e-4) / (0.04 + 0.36 + 1e-4), 1e-6);
    capture::Image x = Noise(20, 18, 3);
    EXPECT_NEAR(*MaskedSsim(x, x, {}), 1.0, 1e-12);
}

TEST(Ssim, MatchesTheDefinitionWithA2DWindowInTheMask) {
    // The definition computed directly: an 11x11 Gaussian window (sigma 1.5) per pixel, moments
    // weighted by it, averaged over channels and masked pixels with the window inside.
    const int w = 24, h = 20;
    capture::Image x = Noise(w, h, 1), y = Noise(w, h, 2), mask(w, h, 1);
    for (size_t i = 0; i < y.pixels.size(); ++i) y.pixels[i] = 0.6f * x.pixels[i] + 0.4f * y.pixels[i];
    for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) mask.at(i, j, 0) = (i + 2 * j) % 3 != 0 ? 1.f : 0.f;
    double wsum = 0, win[11][11];
    for (int dj = -5; dj <= 5; ++dj)
        for (int di = -5; di <= 5; ++di) wsum += win[dj + 5][di + 5] = std::exp(-(di * di + dj * dj) / (2 * 1.5 * 1.5));
    double sum = 0;
    int n = 0;
    for (int c = 0; c < 3; ++c)
        for (int j = 5; j < h - 5; ++j)
            for (int i = 5; i < w - 5; ++i) {
                if (mask.at(i, j, 0) < 0.5f) continue;
                double mx = 0, my = 0, xx = 0, yy = 0, xy = 0;
                for (int dj = -5; dj <= 5; ++dj)
                    for (int di = -5; di <= 5; ++di) {
                        double wt = win[dj + 5][di + 5] / wsum, a = x.at(i + di, j + dj, c),
                               b = y.at(i + di, j + dj, c);
                        mx += wt * a, my += wt * b, xx += wt * a * a, yy += wt * b * b, xy += wt * a * b;
                    }
                double vx = xx - mx * mx, vy = yy - my * my, cxy = xy - mx * my;
                sum += (2 * mx * my + 1e-4) * (2 * cxy + 9e-4) / ((mx * mx + my * my + 1e-4) * (vx + vy + 9e-4));
                ++n;
            }
    auto s = MaskedSsim(x, y, mask);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_NEAR(*s, sum / n, 1e-9);
    EXPECT_LT(*s, 0.95);
    EXPECT_GT(*s, 0.3);
    EXPECT_FALSE(MaskedSsim(Noise(10, 30, 1), Noise(10, 30, 2), {}).ok());  // narrower than the window
}

// CIELAB (D65) of the sRGB primaries, from the colour-science literature, Hunt-adjusted.
double HyAbOfHunt(double l1, double a1, double b1, double l2, double a2, double b2) {
    return std::abs(l1 - l2) + std::hypot(0.01 * l1 * a1 - 0.01 * l2 * a2, 0.01 * l1 * b1 - 0.01 * l2 * b2);
}

TEST(Flip, UniformImagesGiveTheCompressedColourDifference) {
    // Uniform images have no features (every derivative filter sums to zero) and the CSF keeps
    // their colour, so FLIP is the compressed HyAB difference of their CIELAB colours.
    const double cmax = std::pow(HyAbOfHunt(87.737, -86.185, 83.181, 32.303, 79.197, -107.864), 0.7),
                 pccmax = 0.4 * cmax;
    auto black_white = MaskedFlip(Uniform(40, 40, 0, 0, 0), Uniform(40, 40, 1, 1, 1), {});
    ASSERT_TRUE(black_white.ok()) << black_white.status();
    double d = std::pow(100.0, 0.7);  // L 0 against L 100, no chroma
    EXPECT_NEAR(*black_white, 0.95 + (d - pccmax) / (cmax - pccmax) * 0.05, 1e-3);
    // Two greys: L = 116 Y^(1/3) - 16 with Y the decoded sRGB value; below pc x cmax.
    auto lightness = [](double srgb) { return 116 * std::cbrt(std::pow((srgb + 0.055) / 1.055, 2.4)) - 16; };
    auto greys = MaskedFlip(Uniform(40, 40, 0.5f, 0.5f, 0.5f), Uniform(40, 40, 0.55f, 0.55f, 0.55f), {});
    double dg = std::pow(lightness(0.55) - lightness(0.5), 0.7);
    ASSERT_LT(dg, pccmax);
    EXPECT_NEAR(*greys, dg * 0.95 / pccmax, 1e-3);
    capture::Image x = Noise(30, 30, 5);
    EXPECT_NEAR(*MaskedFlip(x, x, {}), 0.0, 1e-9);
}

TEST(Flip, AMovedEdgeErrsNearTheEdgeOnlyAndSymmetrically) {
    // A vertical edge at x = 30 against one at x = 32: the error lives within the filters' reach
    // of the edges (CSF radius 10, feature radius 9 pixels at 67 pixels per degree) and is zero
    // far from them, where both images are the same uniform colour.
    capture::Image a = Uniform(64, 24, 0.2f, 0.3f, 0.4f), b = a;
    for (int y = 0; y < 24; ++y)
        for (int x = 0; x < 64; ++x)
            for (int c = 0; c < 3; ++c) {
                if (x >= 30) a.at(x, y, c) = 0.8f;
                if (x >= 32) b.at(x, y, c) = 0.8f;
            }
    auto map = FlipErrorMap(a, b);
    ASSERT_TRUE(map.ok()) << map.status();
    EXPECT_GT(map->at(31, 12, 0), 0.5f);
    EXPECT_NEAR(map->at(2, 12, 0), 0.f, 1e-6);
    EXPECT_NEAR(map->at(61, 12, 0), 0.f, 1e-6);
    auto back = FlipErrorMap(b, a);
    for (size_t i = 0; i < map->pixels.size(); ++i) ASSERT_NEAR(map->pixels[i], back->pixels[i], 1e-6);
    capture::Image near(64, 24, 1), far(64, 24, 1);
    for (int y = 0; y < 24; ++y) near.at(31, y, 0) = far.at(3, y, 0) = 1;
    EXPECT_GT(*MaskedFlip(a, b, near), 100 * *MaskedFlip(a, b, far) + 0.1);
}

TEST(Metrics, CompareDisplayScoresTheEncodedImages) {
    // Linear 0.25 and 1.5: on display 0.537 and 1 (clamped), PSNR of that difference.
    capture::Image a = Uniform(16, 16, 0.25f, 0.25f, 0.25f), b = Uniform(16, 16, 1.5f, 1.5f, 1.5f);
    auto s = CompareDisplay(a, b, {});
    ASSERT_TRUE(s.ok()) << s.status();
    double da = 1.055 * std::pow(0.25, 1 / 2.4) - 0.055;
    EXPECT_NEAR(s->psnr_db, -20 * std::log10(1 - da), 1e-4);
    EXPECT_NEAR(s->ssim, (2 * da + 1e-4) / (da * da + 1 + 1e-4), 1e-5);
    EXPECT_GT(s->flip, 0.1);
    auto same = CompareDisplay(b, Uniform(16, 16, 3.f, 3.f, 3.f), {});  // both clip to white
    EXPECT_TRUE(std::isinf(same->psnr_db));
    EXPECT_NEAR(same->flip, 0.0, 1e-9);
}

}  // namespace
}  // namespace groomlight::metrics
