#include "core/scene/frame_split.h"

#include <gtest/gtest.h>

namespace groomlight::scene {
namespace {

// 3 cameras x 4 lights; cam2 and L3 are test; frame (cam0, L1) is back-lit.
capture::Capture Grid() {
    capture::Capture c;
    for (int i = 0; i < 3; ++i) {
        capture::Camera cam;
        cam.id = "cam" + std::to_string(i);
        c.cameras.push_back(cam);
    }
    for (int l = 0; l < 4; ++l) c.lights.push_back({"L" + std::to_string(l), {}, {1, 1, 1}});
    for (size_t cam = 0; cam < 3; ++cam)
        for (size_t l = 0; l < 4; ++l) {
            capture::Frame f;
            f.camera = cam;
            f.light = l;
            f.back_lit = cam == 0 && l == 1;
            c.frames.push_back(f);
        }
    c.splits.test_cameras = {"cam2"};
    c.splits.test_lights = {"L3"};
    return c;
}

TEST(FrameSplit, RolesFollowTheManifestSplitsAndBackLighting) {
    capture::Capture c = Grid();
    FrameSplit split(c);
    ASSERT_EQ(split.num_frames(), 12u);
    // Test frames: all of cam2 (4) and L3 on cam0 and cam1 (2).
    EXPECT_EQ(split.CountTest(), 6u);
    EXPECT_TRUE(split.IsNovelView(8) && !split.IsNovelLight(8));  // cam2, L0
    EXPECT_TRUE(split.IsNovelLight(3) && !split.IsNovelView(3));  // cam0, L3
    EXPECT_TRUE(split.IsNovelView(11) && split.IsNovelLight(11));  // cam2, L3
    // The back-lit training frame trains only when asked.
    EXPECT_TRUE(split.IsBackLit(1));
    EXPECT_FALSE(split.IsTrain(1));
    EXPECT_TRUE(split.IsTrain(1, /*use_back_lit=*/true));
    EXPECT_FALSE(split.IsTrain(3, true));  // a test frame never trains
    EXPECT_EQ(split.train_lights(), (std::set<size_t>{0, 1, 2}));  // L1 through cam1
    EXPECT_EQ(split.train_cameras(), (std::set<size_t>{0, 1}));
    EXPECT_TRUE(split.IsTestLight(3));
    EXPECT_FALSE(split.IsTestLight(0));
}

TEST(FrameSplit, ABackLitTestFrameIsNotScored) {
    capture::Capture c = Grid();
    c.frames[3].back_lit = true;  // cam0, L3
    FrameSplit split(c);
    EXPECT_TRUE(split.IsTest(3));
    EXPECT_FALSE(split.IsScoredTest(3));
    EXPECT_TRUE(split.IsScoredTest(7));
}

TEST(EveryNth, CountsFromTheMiddleOfTheFirstN) {
    std::set<size_t> all{10, 11, 12, 13, 14, 15, 16};
    EXPECT_EQ(EveryNth(all, 3), (std::set<size_t>{11, 14}));
    EXPECT_EQ(EveryNth(all, 5), (std::set<size_t>{12}));
    // Below 2 counts as 2, so never every member.
    EXPECT_EQ(EveryNth(all, 1), (std::set<size_t>{11, 13, 15}));
    EXPECT_TRUE(EveryNth({}, 4).empty());
}

}  // namespace
}  // namespace groomlight::scene
