#include "core/capture/manifest.h"

#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/capture/image_io.h"
#include "core/geometry/strand_io.h"

namespace groomlight::capture {
namespace {

using json = nlohmann::json;

// A small valid capture on disk: 2 cameras x 2 lights, EXR images, PNG masks, .hair strands.
class ManifestTest : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "manifest" /
            ::testing::UnitTest::GetInstance()->current_test_info()->name();
        std::filesystem::remove_all(dir_);
        std::filesystem::create_directories(dir_ / "images");
        std::filesystem::create_directories(dir_ / "masks");
        Image img(8, 6, 3), mask(8, 6, 1);
        for (const char* cam : {"cam00", "cam01"}) {
            for (const char* light : {"L000", "L001"})
                ASSERT_TRUE(WriteExr(dir_ / "images" / (std::string(cam) + "_" + light + ".exr"), img).ok());
            ASSERT_TRUE(WritePng(dir_ / "masks" / (std::string(cam) + ".png"), mask, true).ok());
        }
        geometry::StrandSet strands;
        strands.AddStrand({{0, 1.5f, 0}, {0, 1.4f, 0.01f}});
        ASSERT_TRUE(geometry::WriteStrands(strands, dir_ / "hair.hair").ok());
        doc_ = json::parse(R"({
          "format": "groomlight.capture/1", "units": "meters",
          "cameras": [
            {"id": "cam00", "width": 8, "height": 6, "K": [[10,0,3.5],[0,10,2.5],[0,0,1]],
             "world_to_camera": [[1,0,0,0],[0,1,0,-1.5],[0,0,1,1]], "distortion": [0.1,0,0,0,0]},
            {"id": "cam01", "width": 8, "height": 6, "K": [[10,0,3.5],[0,10,2.5],[0,0,1]],
             "world_to_camera": [[-1,0,0,0],[0,1,0,-1.5],[0,0,-1,1]]}],
          "lights": [{"id": "L000", "type": "point", "position": [1,2,1], "intensity": [1,1,1]},
                     {"id": "L001", "type": "point", "position": [-1,2,1], "intensity": [2,2,2]}],
          "frames": [
            {"camera": "cam00", "light": "L000", "image": "images/cam00_L000.exr", "mask": "masks/cam00.png", "exposure": 1.0},
            {"camera": "cam00", "light": "L001", "image": "images/cam00_L001.exr", "mask": "masks/cam00.png"},
            {"camera": "cam01", "light": "L000", "image": "images/cam01_L000.exr", "mask": "masks/cam01.png"},
            {"camera": "cam01", "light": "L001", "image": "images/cam01_L001.exr", "mask": "masks/cam01.png"}],
          "hair": {"strands": "hair.hair", "scale_to_meters": 1.0, "radius": 4e-5},
          "splits": {"test_cameras": ["cam01"], "test_lights": ["L001"]},
          "extra": {"anything": [1, 2, 3]}
        })");
    }

    ManifestReport Validate(const json& doc) {
        ManifestReport report;
        ParseCaptureManifest(doc.dump(), dir_, {}, report);
        return report;
    }

    // Asserts that some issue has exactly this pointer and mentions `words`.
    static void ExpectIssue(const ManifestReport& report, const std::string& pointer, const std::string& words) {
        for (const auto& issue : report.issues) {
            if (issue.pointer == pointer && issue.message.find(words) != std::string::npos) return;
        }
        std::string all;
        for (const auto& issue : report.issues) all += "\n  " + issue.ToString();
        ADD_FAILURE() << "no issue at " << pointer << " mentioning '" << words << "'; got:" << all;
    }

    std::filesystem::path dir_;
    json doc_;
};

TEST_F(ManifestTest, ValidCaptureLoads) {
    std::ofstream(dir_ / "capture.json") << doc_.dump();
    auto capture = LoadCapture(dir_);
    ASSERT_TRUE(capture.ok()) << capture.status();
    EXPECT_EQ(capture->cameras.size(), 2u);
    EXPECT_EQ(capture->frames.size(), 4u);
    EXPECT_EQ(capture->frames[2].camera, 1u);
    EXPECT_DOUBLE_EQ(capture->cameras[0].distortion[0], 0.1);
    EXPECT_TRUE(capture->IsTestCamera(1));
    EXPECT_TRUE(capture->IsTestLight(1));
    EXPECT_DOUBLE_EQ(capture->lights[1].intensity.x, 2.0);
    ManifestReport deep;
    CheckCaptureFiles(*capture, deep);
    EXPECT_TRUE(deep.ok()) << deep.ToStatus("deep");
}

TEST_F(ManifestTest, WriteThenReadRoundTrip) {
    std::ofstream(dir_ / "capture.json") << doc_.dump();
    auto capture = LoadCapture(dir_);
    ASSERT_TRUE(capture.ok());
    ASSERT_TRUE(WriteCaptureManifest(*capture).ok());
    auto again = LoadCapture(dir_);
    ASSERT_TRUE(again.ok()) << again.status();
    EXPECT_EQ(CaptureManifestToJson(*again), CaptureManifestToJson(*capture));
    EXPECT_EQ(again->cameras[1].R[0][0], -1.0);
}

TEST_F(ManifestTest, MissingFile) {
    doc_["frames"][2]["image"] = "images/missing.exr";
    ExpectIssue(Validate(doc_), "/frames/2/image", "file not found");
}

TEST_F(ManifestTest, WrongMatrixShape) {
    doc_["cameras"][0]["K"] = json::parse("[[10,0,3.5],[0,10,2.5]]");
    doc_["cameras"][1]["world_to_camera"][1] = json::parse("[0,1,0]");
    auto report = Validate(doc_);
    ExpectIssue(report, "/cameras/0/K", "wrong shape");
    ExpectIssue(report, "/cameras/1/world_to_camera/1", "wrong shape");
}

TEST_F(ManifestTest, UnknownCameraAndLightIds) {
    doc_["frames"][1]["camera"] = "cam99";
    doc_["splits"]["test_lights"][0] = "L777";
    auto report = Validate(doc_);
    ExpectIssue(report, "/frames/1/camera", "unknown camera id 'cam99'");
    ExpectIssue(report, "/splits/test_lights/0", "unknown light id 'L777'");
}

TEST_F(ManifestTest, NonFiniteNumbers) {
    // Python's json.dump writes bare NaN / Infinity tokens: each is named by its pointer.
    std::string text = doc_.dump();
    std::string needle = "\"position\":[1,2,1]";
    size_t at = text.find(needle);
    ASSERT_NE(at, std::string::npos);
    text.replace(at, needle.size(), "\"position\":[1,NaN,1]");
    at = text.find("[[10,0,3.5]");
    text.replace(at, 11, "[[10,0,-Infinity]");
    ManifestReport report;
    ParseCaptureManifest(text, dir_, {}, report);
    ExpectIssue(report, "/lights/0/position/1", "finite number, found NaN");
    ExpectIssue(report, "/cameras/0/K/0/2", "finite number, found -Infinity");
    // The same word inside a string is left alone.
    json named = doc_;
    named["extra"]["note"] = "NaN is fine in text";
    EXPECT_TRUE(Validate(named).ok());
    // Numbers too large for a double are a syntax-level error for the document.
    text = doc_.dump();
    text.replace(text.find(needle), needle.size(), "\"position\":[1,1e999,1]");
    ManifestReport overflow;
    ParseCaptureManifest(text, dir_, {}, overflow);
    ExpectIssue(overflow, "", "1e999");
}

TEST_F(ManifestTest, DuplicateIdsAndFrames) {
    doc_["cameras"][1]["id"] = "cam00";
    doc_["lights"][1]["id"] = "L000";
    doc_["frames"][1]["light"] = "L000";
    auto report = Validate(doc_);
    ExpectIssue(report, "/cameras/1/id", "duplicate camera id");
    ExpectIssue(report, "/lights/1/id", "duplicate light id");
    ExpectIssue(report, "/frames/1", "duplicate frame");
}

TEST_F(ManifestTest, UnknownKeysRejectedExceptUnderExtra) {
    doc_["cameras"][0]["focal"] = 3;
    doc_["colour"] = "brown";
    doc_["extra"]["colour"] = "fine here";
    auto report = Validate(doc_);
    ExpectIssue(report, "/cameras/0/focal", "unknown key");
    ExpectIssue(report, "/colour", "unknown key");
    EXPECT_EQ(report.issues.size(), 2u);
}

TEST_F(ManifestTest, AllProblemsReportedTogether) {
    doc_["format"] = "other/2";
    doc_["cameras"][0]["width"] = -3;
    doc_["cameras"][1]["world_to_camera"] = json::parse("[[2,0,0,0],[0,1,0,0],[0,0,1,0]]");
    doc_["frames"][0]["exposure"] = 0;
    doc_["hair"].erase("strands");
    auto report = Validate(doc_);
    ExpectIssue(report, "/format", "groomlight.capture/1");
    ExpectIssue(report, "/cameras/0/width", "integer");
    ExpectIssue(report, "/cameras/1/world_to_camera", "not a rotation");
    ExpectIssue(report, "/frames/0/exposure", "positive");
    ExpectIssue(report, "/hair/strands", "missing");
    EXPECT_GE(report.issues.size(), 5u);
    Status s = report.ToStatus("capture");
    EXPECT_NE(s.message().find("/frames/0/exposure"), std::string::npos);
}

TEST_F(ManifestTest, DeepCheckFindsSizeMismatchAndBadImage) {
    Image wrong(5, 5, 3);
    ASSERT_TRUE(WriteExr(dir_ / "images/cam01_L001.exr", wrong).ok());
    std::ofstream(dir_ / "images/cam00_L001.exr") << "garbage";
    std::ofstream(dir_ / "capture.json") << doc_.dump();
    auto capture = LoadCapture(dir_);
    ASSERT_TRUE(capture.ok());
    ManifestReport report;
    CheckCaptureFiles(*capture, report);
    ExpectIssue(report, "/frames/3/image", "5x5");
    ExpectIssue(report, "/frames/1/image", "cannot decode");
}

TEST_F(ManifestTest, DeepExtraIsRefusedBeforeParsing) {
    std::string text = doc_.dump();
    text.insert(text.rfind('}'), R"(, "deep": )" + std::string(200000, '[') + std::string(200000, ']'));
    ManifestReport report;
    EXPECT_FALSE(ParseCaptureManifest(text, dir_, {}, report));
    ExpectIssue(report, "", "nests deeper than 64 levels");
}

TEST_F(ManifestTest, CameraSizeIsBounded) {
    json doc = doc_;
    doc["cameras"][0]["width"] = 65536;
    ExpectIssue(Validate(doc), "/cameras/0/width", "1..16384");
    doc["cameras"][0]["width"] = 16384;
    doc["cameras"][0]["height"] = 16384;
    ExpectIssue(Validate(doc), "/cameras/0/width", "over the limit of 67108864 pixels");
}

// The fit reads frames through these: a wrong-size or two-channel image is refused, not indexed.
TEST_F(ManifestTest, FrameReadersCheckTheCamera) {
    ASSERT_TRUE(WriteExr(dir_ / "images/cam01_L001.exr", Image(5, 5, 3)).ok());
    ASSERT_TRUE(WriteExr(dir_ / "images/cam01_L000.exr", Image(8, 6, 2)).ok());
    ASSERT_TRUE(WritePng(dir_ / "masks/cam01.png", Image(4, 6, 1), true).ok());
    std::ofstream(dir_ / "capture.json") << doc_.dump();
    auto capture = LoadCapture(dir_);
    ASSERT_TRUE(capture.ok()) << capture.status();
    ASSERT_TRUE(ReadFrameImage(*capture, 0).ok());
    ASSERT_TRUE(ReadFrameMask(*capture, 0).ok());
    auto wrong_size = ReadFrameImage(*capture, 3);
    EXPECT_NE(wrong_size.status().message().find("/frames/3/image: "), std::string::npos) << wrong_size.status();
    EXPECT_NE(wrong_size.status().message().find("is 5x5 but camera 'cam01' is 8x6"), std::string::npos);
    auto two_channels = ReadFrameImage(*capture, 2);
    EXPECT_NE(two_channels.status().message().find("2 channels; expected 3 (RGB) or 4 (RGBA)"), std::string::npos)
        << two_channels.status();
    auto mask = ReadFrameMask(*capture, 2);
    EXPECT_NE(mask.status().message().find("/frames/2/mask: "), std::string::npos) << mask.status();
    ManifestReport report;
    CheckCaptureFiles(*capture, report);
    ExpectIssue(report, "/frames/2/image", "2 channels");
    ExpectIssue(report, "/frames/3/mask", "mask is 4x6");
}

// A symbolic link inside the capture may not lead outside it: the bytes would be another file's.
TEST_F(ManifestTest, LinksLeavingTheCaptureAreRefused) {
    const auto outside = dir_.parent_path() / (dir_.filename().string() + "-outside.exr");
    ASSERT_TRUE(WriteExr(outside, Image(8, 6, 3)).ok());
    std::filesystem::remove(dir_ / "images/cam00_L001.exr");
    std::filesystem::create_symlink(outside, dir_ / "images/cam00_L001.exr");
    std::filesystem::remove(dir_ / "images/cam01_L001.exr");
    std::filesystem::create_symlink("cam01_L000.exr", dir_ / "images/cam01_L001.exr");  // inside: fine
    ManifestReport report = Validate(doc_);
    ExpectIssue(report, "/frames/1/image", "resolves outside the capture directory");
    EXPECT_EQ(report.issues.size(), 1u);
}

TEST_F(ManifestTest, MissingManifest) {
    auto capture = LoadCapture(dir_ / "nowhere");
    EXPECT_EQ(capture.status().code(), absl::StatusCode::kNotFound);
}

// The head's albedo: read and written back when given, named when wrong.
TEST_F(ManifestTest, HeadAlbedoIsReadCheckedAndWrittenBack) {
    std::ofstream(dir_ / "head.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    json doc = doc_;
    doc["head"] = {{"mesh", "head.obj"}, {"albedo", {0.45, 0.32, 0.26}}};
    ManifestReport report;
    auto cap = ParseCaptureManifest(doc.dump(), dir_, {}, report);
    ASSERT_TRUE(cap.has_value()) << report.ToStatus("manifest");
    ASSERT_TRUE(cap->head && cap->head->albedo);
    EXPECT_EQ(cap->head->albedo->y, 0.32);
    ManifestReport again;
    auto back = ParseCaptureManifest(CaptureManifestToJson(*cap), dir_, {}, again);
    ASSERT_TRUE(back && back->head->albedo) << again.ToStatus("written back");
    EXPECT_EQ(*back->head->albedo, *cap->head->albedo);
    doc["head"].erase("albedo");  // optional: the fit's (or the default) then
    EXPECT_TRUE(Validate(doc).ok());
    for (const json& bad : {json{-0.1, 0.3, 0.3}, json{0.2, 1.5, 0.3}}) {
        doc["head"]["albedo"] = bad;
        ExpectIssue(Validate(doc), "/head/albedo", "in [0, 1]");
    }
    doc["head"]["albedo"] = {0.2, 0.3};
    ExpectIssue(Validate(doc), "/head/albedo", "wrong shape");
    doc["head"]["albedo"] = "grey";
    ExpectIssue(Validate(doc), "/head/albedo", "wrong shape");
}

// The head's albedo texture: read and written back; a missing file, a mesh without texture
// coordinates, a wrong channel count or values outside [0, 1] are named at /head/albedo_texture.
TEST_F(ManifestTest, HeadAlbedoTextureIsReadCheckedAndWrittenBack) {
    std::ofstream(dir_ / "head.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n";
    std::ofstream(dir_ / "flat.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    Image texture(4, 4, 3);
    std::fill(texture.pixels.begin(), texture.pixels.end(), 0.4f);
    ASSERT_TRUE(WriteExr(dir_ / "albedo.exr", texture, false).ok());
    json doc = doc_;
    doc["head"] = {{"mesh", "head.obj"}, {"albedo_texture", "albedo.exr"}};
    ManifestReport report;
    auto cap = ParseCaptureManifest(doc.dump(), dir_, {}, report);
    ASSERT_TRUE(cap.has_value()) << report.ToStatus("manifest");
    EXPECT_EQ(cap->head->albedo_texture, "albedo.exr");
    EXPECT_TRUE(cap->head->albedo_stated());
    ManifestReport again;
    auto back = ParseCaptureManifest(CaptureManifestToJson(*cap), dir_, {}, again);
    ASSERT_TRUE(back.has_value()) << again.ToStatus("written back");
    EXPECT_EQ(back->head->albedo_texture, "albedo.exr");
    auto files_problem = [&](const json& d) {
        std::ofstream(dir_ / "capture.json") << d.dump();
        auto loaded = LoadCapture(dir_);
        EXPECT_TRUE(loaded.ok()) << loaded.status();
        ManifestReport r;
        if (loaded.ok()) CheckCaptureFiles(*loaded, r);
        return r;
    };
    EXPECT_TRUE(files_problem(doc).ok());
    json both = doc;
    both["head"]["albedo"] = {0.3, 0.3, 0.3};
    ExpectIssue(Validate(both), "/head/albedo_texture", "not both");
    json missing = doc;
    missing["head"]["albedo_texture"] = "nowhere.exr";
    ExpectIssue(Validate(missing), "/head/albedo_texture", "file not found");
    json flat = doc;
    flat["head"]["mesh"] = "flat.obj";
    ExpectIssue(files_problem(flat), "/head/albedo_texture", "no texture coordinates");
    ASSERT_TRUE(WriteExr(dir_ / "albedo.exr", Image(4, 4, 2), false).ok());
    ExpectIssue(files_problem(doc), "/head/albedo_texture", "3 or 4 channels");
    texture.pixels[7] = 1.25f;
    ASSERT_TRUE(WriteExr(dir_ / "albedo.exr", texture, false).ok());
    ExpectIssue(files_problem(doc), "/head/albedo_texture", "1 values lie outside [0, 1]");
}

TEST_F(ManifestTest, CurveBasisDefaultsToCatmullRomAndIsChecked) {
    ManifestReport report;
    auto cap = ParseCaptureManifest(doc_.dump(), dir_, {}, report);
    ASSERT_TRUE(cap.has_value()) << report.ToStatus("manifest");
    EXPECT_EQ(cap->hair.curve_basis, "catmull_rom");
    json doc = doc_;
    doc["hair"]["curve_basis"] = "linear";
    ManifestReport linear;
    auto lin = ParseCaptureManifest(doc.dump(), dir_, {}, linear);
    ASSERT_TRUE(lin.has_value()) << linear.ToStatus("manifest");
    EXPECT_EQ(lin->hair.curve_basis, "linear");
    ManifestReport again;  // written back as read
    auto back = ParseCaptureManifest(CaptureManifestToJson(*lin), dir_, {}, again);
    ASSERT_TRUE(back.has_value()) << again.ToStatus("written back");
    EXPECT_EQ(back->hair.curve_basis, "linear");
    doc["hair"]["curve_basis"] = "bezier";
    ExpectIssue(Validate(doc), "/hair/curve_basis", "linear, bspline or catmull_rom");
}

}  // namespace
}  // namespace groomlight::capture
