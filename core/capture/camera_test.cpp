#include "core/capture/camera.h"

#include <gtest/gtest.h>

#include "core/base/rng.h"

namespace groomlight::capture {
namespace {

Camera DistortedCamera() {
    Camera cam = Camera::LookAt("c", 128, 96, {0.3, 1.6, 0.9}, {0, 1.5, 0}, {0, 1, 0}, 40);
    cam.fx = 150;
    cam.fy = 138;
    cam.cx = 70.3;
    cam.cy = 41.7;
    cam.distortion = {-0.21, 0.08, 0.0013, -0.0007, -0.012};
    return cam;
}

TEST(Camera, LookAtPutsTargetAtPrincipalPointAndRightIsRight) {
    Camera cam = Camera::LookAt("c", 64, 48, {0, 0, 2}, {0, 0, 0}, {0, 1, 0}, 45);
    auto px = cam.Project({0, 0, 0});
    ASSERT_TRUE(px);
    EXPECT_NEAR(px->x, 31.5, 1e-9);
    EXPECT_NEAR(px->y, 23.5, 1e-9);
    // Camera at +z looking down -z with +y up: world +x is image right, world +y is image up.
    EXPECT_GT(cam.Project({0.1, 0, 0})->x, 31.5);
    EXPECT_LT(cam.Project({0, 0.1, 0})->y, 23.5);
    Vec3d pos = cam.Position();
    EXPECT_NEAR(pos.z, 2.0, 1e-12);
    EXPECT_FALSE(cam.Project({0, 0, 3}));  // behind
}

TEST(Camera, DistortionRoundTrip) {
    Camera cam = DistortedCamera();
    Pcg32 rng(1);
    double worst = 0;
    for (int i = 0; i < 2000; ++i) {
        Vec2<double> xn{0.6 * (rng.NextDouble() - 0.5), 0.5 * (rng.NextDouble() - 0.5)};
        Vec2<double> back = cam.Undistort(cam.Distort(xn));
        worst = std::max({worst, std::abs(back.x - xn.x), std::abs(back.y - xn.y)});
    }
    EXPECT_LT(worst, 1e-10);
}

TEST(Camera, PixelToRayToPixelRoundTripWithDistortion) {
    Camera cam = DistortedCamera();
    Vec3d origin = cam.Position();
    double worst = 0;
    for (int y = 0; y < cam.height; y += 7) {
        for (int x = 0; x < cam.width; x += 7) {
            Vec3d d = cam.PixelDirection(x, y);
            auto px = cam.Project(origin + d * 0.8);
            ASSERT_TRUE(px);
            worst = std::max({worst, std::abs(px->x - x), std::abs(px->y - y)});
        }
    }
    EXPECT_LT(worst, 1e-7);
}

TEST(Camera, WorldToPixelToWorldRoundTrip) {
    Camera cam = DistortedCamera();
    Pcg32 rng(2);
    for (int i = 0; i < 200; ++i) {
        Vec3d p(0.1 * (rng.NextDouble() - 0.5), 1.5 + 0.1 * (rng.NextDouble() - 0.5), 0.1 * (rng.NextDouble() - 0.5));
        auto px = cam.Project(p);
        ASSERT_TRUE(px);
        Vec3d d = cam.PixelDirection(px->x, px->y);
        Vec3d o = cam.Position();
        double depth = Length(p - o);
        Vec3d q = o + d * depth;
        EXPECT_LT(Length(q - p), 1e-9);
    }
}

}  // namespace
}  // namespace groomlight::capture

#include "core/capture/light_stage.h"

namespace groomlight::capture {
namespace {

TEST(LightStage, OpenIlluminationLayout) {
    auto lights =
        ReadLightStagePositions(std::string(GROOMLIGHT_SHARED_DATA) + "/lightstage/openillumination_142_lights.json");
    ASSERT_TRUE(lights.ok()) << lights.status();
    ASSERT_EQ(lights->size(), 142u);
    for (const Vec3d& p : *lights) {
        EXPECT_GT(Length(p), 0.9);
        EXPECT_LT(Length(p), 1.1);
    }
    EXPECT_EQ(ReadLightStagePositions("/nope.json").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace groomlight::capture
