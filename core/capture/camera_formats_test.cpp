#include "core/capture/camera_formats.h"

#include <gtest/gtest.h>

#include <fstream>

namespace groomlight::capture {
namespace {
namespace fs = std::filesystem;

fs::path OutDir(const std::string& name) {
    fs::path d = fs::path(GROOMLIGHT_TEST_OUTPUT) / "camera_formats" / name;
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

void ExpectSameCamera(const Camera& a, const Camera& b, double tol) {
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.width, b.width);
    EXPECT_EQ(a.height, b.height);
    for (double d : {a.fx - b.fx, a.fy - b.fy, a.cx - b.cx, a.cy - b.cy}) EXPECT_NEAR(d, 0, tol) << a.id;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(a.R[size_t(r)][size_t(c)], b.R[size_t(r)][size_t(c)], tol) << a.id;
        EXPECT_NEAR(a.t[size_t(r)], b.t[size_t(r)], tol) << a.id;
    }
    for (size_t k = 0; k < 5; ++k) EXPECT_NEAR(a.distortion[k], b.distortion[k], tol) << a.id;
}

// pbrt-v3's cameras of pbrt_lite, and a distorted look-at camera, out to each format and back.
TEST(CameraFormats, RoundTripsKeepTheCameras) {
    auto cap = LoadCapture(GROOMLIGHT_SHARED_DATA "/pbrt_lite");
    ASSERT_TRUE(cap.ok()) << cap.status();
    std::vector<Camera> cams = cap->cameras;
    Camera d = Camera::LookAt("distorted", 640, 480, Vec3d(0.3, 1.7, 0.9), Vec3d(0, 1.6, 0), Vec3d(0, 1, 0), 35);
    d.distortion = {-0.12, 0.03, 0.001, -0.0005, 0};
    d.cx += 3.25;
    cams.push_back(d);
    const fs::path dir = OutDir("roundtrip");
    ASSERT_TRUE(WriteNerfstudio(cams, dir / "transforms.json").ok());
    ASSERT_TRUE(WriteColmapText(cams, dir / "text").ok());
    ASSERT_TRUE(WriteColmapBinary(cams, dir / "bin").ok());
    for (const fs::path& p : {dir / "transforms.json", dir / "text", dir / "bin"}) {
        auto back = ReadCameras(p);
        ASSERT_TRUE(back.ok()) << p << ": " << back.status();
        ASSERT_EQ(back->size(), cams.size()) << p;
        for (size_t i = 0; i < cams.size(); ++i) ExpectSameCamera((*back)[i], cams[i], 1e-9);
        // And the same world point lands on the same pixel.
        for (size_t i = 0; i < cams.size(); ++i) {
            auto a = cams[i].Project(Vec3d(0.01, 1.6, 0.02)), b = (*back)[i].Project(Vec3d(0.01, 1.6, 0.02));
            ASSERT_EQ(a.has_value(), b.has_value());
            if (!a) continue;
            EXPECT_NEAR(a->x, b->x, 1e-7);
            EXPECT_NEAR(a->y, b->y, 1e-7);
        }
    }
}

// Hand-written models with known answers: COLMAP puts the top-left pixel's centre at (0.5, 0.5),
// nerfstudio looks down -z with y up.
TEST(CameraFormats, ConventionsOfEachFormat) {
    const fs::path dir = OutDir("known");
    std::ofstream(dir / "cameras.txt") << "# a comment\n7 SIMPLE_RADIAL 640 480 500 320 240 0.01\n";
    std::ofstream(dir / "images.txt") << "# IMAGE_ID ...\n3 1 0 0 0 0.1 0.2 0.3 7 views/cam_a.jpg\n\n";
    auto colmap = ReadColmap(dir);
    ASSERT_TRUE(colmap.ok()) << colmap.status();
    ASSERT_EQ(colmap->size(), 1u);
    const Camera& c = (*colmap)[0];
    EXPECT_EQ(c.id, "cam_a");
    EXPECT_EQ(c.fx, 500);
    EXPECT_EQ(c.fy, 500);
    EXPECT_EQ(c.cx, 319.5);
    EXPECT_EQ(c.cy, 239.5);
    EXPECT_EQ(c.distortion[0], 0.01);
    auto px = c.Project(Vec3d(-0.1, -0.2, 0.7));  // one metre in front of the camera, on its axis
    ASSERT_TRUE(px);
    EXPECT_NEAR(px->x, 319.5, 1e-12);
    EXPECT_NEAR(px->y, 239.5, 1e-12);

    std::ofstream(dir / "transforms.json")
        << R"({"fl_x": 100, "w": 64, "h": 48, "camera_model": "PINHOLE", "frames": [{"file_path": "images/f0.png",
             "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]})";
    auto ns = ReadNerfstudio(dir / "transforms.json");
    ASSERT_TRUE(ns.ok()) << ns.status();
    const Camera& n = (*ns)[0];
    EXPECT_EQ(n.id, "f0");
    EXPECT_EQ(n.fy, 100) << "fl_y defaults to fl_x";
    EXPECT_EQ(n.cx, 31.5) << "cx defaults to the image centre";
    auto ahead = n.Project(Vec3d(0, 0.1, -2));  // in front (-z), above (+y): above the centre in the image
    ASSERT_TRUE(ahead);
    EXPECT_NEAR(ahead->x, 31.5, 1e-12);
    EXPECT_NEAR(ahead->y, 23.5 - 100 * 0.05, 1e-12);
    EXPECT_FALSE(n.Project(Vec3d(0, 0, 2))) << "+z is behind a nerfstudio camera";

    std::ofstream(dir / "cameras.txt") << "1 FULL_OPENCV 640 480 1 1 1 1 0 0 0 0 0 0 0 0\n";
    auto unsupported = ReadColmap(dir);
    EXPECT_EQ(unsupported.status().code(), absl::StatusCode::kUnimplemented);
    EXPECT_NE(unsupported.status().message().find("FULL_OPENCV"), std::string::npos) << unsupported.status();
    std::ofstream(dir / "images.txt") << "1 1 0 0\n\n";
    std::ofstream(dir / "cameras.txt") << "1 PINHOLE 640 480 500 500 320 240\n";
    auto short_line = ReadColmap(dir);
    EXPECT_NE(short_line.status().message().find("images.txt image line 1"), std::string::npos) << short_line.status();
}

TEST(CameraFormats, LightTablesInEachForm) {
    const fs::path dir = OutDir("lights");
    std::ofstream(dir / "lights.csv") << "id,x,y,z,r,g,b\nkey,1,2,3,4,5,6\nfill,0,1,0\n";
    auto csv = ReadLightTable(dir / "lights.csv", Vec3d(9, 9, 9));
    ASSERT_TRUE(csv.ok()) << csv.status();
    ASSERT_EQ(csv->size(), 2u);
    EXPECT_EQ((*csv)[0].id, "key");
    EXPECT_EQ((*csv)[0].intensity.z, 6);
    EXPECT_EQ((*csv)[1].intensity.x, 9) << "the default where a row has none";
    ASSERT_TRUE(WriteLightTableJson(*csv, dir / "lights.json").ok());
    auto json = ReadLightTable(dir / "lights.json", Vec3d(1, 1, 1));
    ASSERT_TRUE(json.ok()) << json.status();
    ASSERT_EQ(json->size(), 2u);
    EXPECT_EQ((*json)[1].id, "fill");
    EXPECT_EQ((*json)[0].position.y, 2);
    auto stage = ReadLightTable(GROOMLIGHT_SHARED_DATA "/lightstage/openillumination_142_lights.json", Vec3d(2, 2, 2));
    ASSERT_TRUE(stage.ok()) << stage.status();
    EXPECT_EQ(stage->size(), 142u);
    EXPECT_EQ((*stage)[5].id, "L005");
    std::ofstream(dir / "bad.csv") << "key,1,2\n";
    EXPECT_NE(ReadLightTable(dir / "bad.csv", Vec3d(1, 1, 1)).status().message().find("line 1"), std::string::npos);
}

}  // namespace
}  // namespace groomlight::capture
