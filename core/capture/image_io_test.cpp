#include "core/capture/image_io.h"

#include <fstream>

#include <OpenImageIO/imageio.h>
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

// A valid EXR of side x side zeros written a row at a time (a few KiB once compressed): a small
// upload whose header asks for gigabytes, as a hostile one would.
void WriteHugeZeroExr(const std::filesystem::path& path, int side) {
    auto out = OIIO::ImageOutput::create(path.string());
    ASSERT_TRUE(out);
    OIIO::ImageSpec spec(side, side, 1, OIIO::TypeDesc::HALF);
    spec.attribute("compression", "zip");
    ASSERT_TRUE(out->open(path.string(), spec));
    std::vector<float> row(size_t(side), 0.f);
    for (int y = 0; y < side; ++y) ASSERT_TRUE(out->write_scanline(y, 0, OIIO::TypeDesc::FLOAT, row.data()));
    ASSERT_TRUE(out->close());
}

TEST(ImageIo, HugeDeclaredSizeRefusedBeforeAllocation) {
    WriteHugeZeroExr(Dir() / "huge.exr", 8200);  // just over 8192 x 8192
    ASSERT_LT(std::filesystem::file_size(Dir() / "huge.exr"), 1u << 20);
    auto info = ReadImageInfo(Dir() / "huge.exr");
    ASSERT_FALSE(info.ok());
    EXPECT_EQ(info.status().code(), absl::StatusCode::kResourceExhausted) << info.status();
    EXPECT_NE(info.status().message().find("8200x8200"), std::string::npos) << info.status();
    EXPECT_EQ(ReadImage(Dir() / "huge.exr").status().code(), absl::StatusCode::kResourceExhausted);
    EXPECT_EQ(ReadMask(Dir() / "huge.exr").status().code(), absl::StatusCode::kResourceExhausted);
}

}  // namespace
}  // namespace groomlight::capture
