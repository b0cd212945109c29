#include "core/scene/capture_validation.h"

#include <gtest/gtest.h>

#include "core/capture/image_io.h"
#include "core/synth/synthesize.h"

namespace groomlight::scene {
namespace {

namespace fs = std::filesystem;

// A fresh tiny synthetic capture (one per test, so that each may break its own).
fs::path TinyCapture(const std::string& name) {
    auto config = synth::Preset("tiny");
    EXPECT_TRUE(config.ok());
    for (const char* o : {"render/train_spp=1", "render/truth_spp=1"}) config = synth::ApplyOverride(*config, o);
    fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "scene" / name;
    synth::SynthControl control;
    control.overwrite = true;
    auto r = synth::Synthesize(*config, dir, GROOMLIGHT_SHARED_DATA, control);
    EXPECT_TRUE(r.ok()) << r.status();
    return dir;
}

std::string Issues(const capture::ManifestReport& report) {
    std::string all;
    for (const auto& issue : report.issues) all += issue.ToString() + "\n";
    return all;
}

TEST(CaptureValidation, EachLevelCatchesWhatTheLevelBelowCannot) {
    const fs::path dir = TinyCapture("levels");
    for (CheckLevel level : {CheckLevel::kManifest, CheckLevel::kFiles, CheckLevel::kDeep})
        EXPECT_TRUE(ValidateCapture(dir, level).ok()) << int(level);

    // A mask of the wrong size: the manifest is fine, the files level names the mask.
    auto cap = capture::LoadCapture(dir);
    ASSERT_TRUE(cap.ok());
    const std::string mask = cap->frames[0].mask;
    ASSERT_TRUE(capture::WritePng(dir / mask, capture::Image(7, 5, 1), true).ok());
    EXPECT_TRUE(ValidateCapture(dir, CheckLevel::kManifest).ok());
    capture::ManifestReport report;
    auto files = ValidateCapture(dir, CheckLevel::kFiles, &report);
    ASSERT_FALSE(files.ok());
    EXPECT_NE(Issues(report).find("/frames/0/mask: mask is 7x5"), std::string::npos) << Issues(report);
    EXPECT_NE(std::string(files.status().message()).find(dir.string()), std::string::npos) << files.status();
}

TEST(CaptureValidation, TheDeepLevelRunsTheFitsPrechecks) {
    const fs::path dir = TinyCapture("deep");
    auto cap = capture::LoadCapture(dir);
    ASSERT_TRUE(cap.ok());
    // An empty mask (every file decodes at its size): only the fit's prechecks see that the
    // strands do not project onto it.
    const std::string mask = cap->frames[0].mask;
    const capture::Camera& cam = cap->cameras[cap->frames[0].camera];
    ASSERT_TRUE(capture::WritePng(dir / mask, capture::Image(cam.width, cam.height, 1), true).ok());
    EXPECT_TRUE(ValidateCapture(dir, CheckLevel::kFiles).ok());
    capture::ManifestReport report;
    auto deep = ValidateCapture(dir, CheckLevel::kDeep, &report);
    ASSERT_FALSE(deep.ok());
    EXPECT_NE(Issues(report).find("do not project onto the mask"), std::string::npos) << Issues(report);
}

TEST(CaptureValidation, AManifestErrorStopsBeforeTheFiles) {
    const fs::path dir = TinyCapture("manifest");
    auto cap = capture::LoadCapture(dir);
    ASSERT_TRUE(cap.ok());
    fs::remove(dir / cap->frames[1].image);
    capture::ManifestReport report;
    ASSERT_FALSE(ValidateCapture(dir, CheckLevel::kDeep, &report).ok());
    ASSERT_EQ(report.issues.size(), 1u) << Issues(report);
    EXPECT_EQ(report.issues[0].pointer, "/frames/1/image");
}

// A capture rendered by pbrt-v3 (an independent renderer) passes every level, and its stated
// head albedo is the one the scene uses.
TEST(CaptureValidation, PbrtLiteIsValidWithItsStatedHeadAlbedo) {
    const fs::path dir = fs::path(GROOMLIGHT_SHARED_DATA) / "pbrt_lite";
    capture::ManifestReport report;
    auto cap = ValidateCapture(dir, CheckLevel::kDeep, &report);
    ASSERT_TRUE(cap.ok()) << cap.status();
    EXPECT_EQ(cap->frames.size(), 128u);
    const Vec3f albedo = HeadAlbedo(*cap);
    EXPECT_FLOAT_EQ(albedo.x, 0.45f);
    EXPECT_FLOAT_EQ(albedo.y, 0.32f);
    EXPECT_FLOAT_EQ(albedo.z, 0.26f);
}

}  // namespace
}  // namespace groomlight::scene
