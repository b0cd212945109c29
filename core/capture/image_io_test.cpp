#include "core/capture/image_io.h"

#include <fstream>

#include <gtest/gtest.h>

namespace groomlight::capture {
namespace {

std::filesystem::path Dir() {
    auto d = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "image_io";
    std::filesystem::create_directories(d);
    return d;
}

TEST(ImageIo, ExrFloatRoundTripExact) {
    Image img(5, 3, 4);
    for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = 0.001f * float(i * i) + 1e-3f;
    ASSERT_TRUE(WriteExr(Dir() / "a.exr", img, /*half=*/false).ok());
    auto back = ReadImage(Dir() / "a.exr");
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->width, 5);
    EXPECT_EQ(back->channels, 4);
    EXPECT_EQ(back->pixels, img.pixels);
}

TEST(ImageIo, ExrHalfWithinHalfPrecision) {
    Image img(4, 4, 3);
    for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = 0.37f * float(i);
    ASSERT_TRUE(WriteExr(Dir() / "h.exr", img).ok());
    auto back = ReadImage(Dir() / "h.exr");
    ASSERT_TRUE(back.ok());
    for (size_t i = 0; i < img.pixels.size(); ++i)
        EXPECT_NEAR(back->pixels[i], img.pixels[i], 1e-3 * (1 + img.pixels[i]));
}

TEST(ImageIo, PngIsSrgbDecoded) {
    Image img(2, 1, 3);
    img.at(0, 0, 0) = 0.5f;
    img.at(1, 0, 1) = 0.04f;
    ASSERT_TRUE(WritePng(Dir() / "s.png", img).ok());
    auto back = ReadImage(Dir() / "s.png");
    ASSERT_TRUE(back.ok());
    // 8-bit quantisation in sRGB space: within half a code value.
    EXPECT_NEAR(back->at(0, 0, 0), 0.5f, 0.004f);
    EXPECT_NEAR(back->at(1, 0, 1), 0.04f, 0.001f);
    EXPECT_NEAR(LinearToSrgb(SrgbToLinear(0.3f)), 0.3f, 1e-6);
}

TEST(ImageIo, MaskThresholdAndErrors) {
    Image m(3, 1, 1);
    m.pixels = {0.f, 0.49f, 0.51f};
    ASSERT_TRUE(WritePng(Dir() / "m.png", m, /*raw=*/true).ok());
    auto mask = ReadMask(Dir() / "m.png");
    ASSERT_TRUE(mask.ok());
    EXPECT_EQ(mask->pixels, (std::vector<float>{0.f, 0.f, 1.f}));
    EXPECT_EQ(ReadImage(Dir() / "nope.exr").status().code(), absl::StatusCode::kNotFound);
    std::ofstream(Dir() / "junk.exr") << "not an image";
    auto junk = ReadImage(Dir() / "junk.exr");
    EXPECT_EQ(junk.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(junk.status().message().find("junk.exr"), std::string::npos);
}

}  // namespace
}  // namespace groomlight::capture
