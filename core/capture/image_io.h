// Image files through OpenImageIO. In memory every image is linear float RGB(A): EXR/HDR are
// read as stored; 8/16-bit PNG/JPEG/TIFF are decoded from sRGB. Masks are read raw and
// thresholded (> 127/255 = hair), never colour-decoded.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "core/base/status.h"

namespace groomlight::capture {

/// The most pixels (width x height) an image may hold: a header may declare any size, and this is
/// checked before anything is allocated. Cameras are held to the same budget.
inline constexpr int64_t kMaxImagePixels = int64_t{1} << 26;  // 8192 x 8192
inline constexpr int kMaxImageSide = 16384;

struct Image {
    int width = 0, height = 0, channels = 0;
    std::vector<float> pixels;  ///< row-major, row 0 at the top, channels interleaved

    Image() = default;
    Image(int w, int h, int c) : width(w), height(h), channels(c), pixels(size_t(w) * h * c, 0.f) {}
    float& at(int x, int y, int c) { return pixels[(size_t(y) * width + x) * channels + c]; }
    float at(int x, int y, int c) const { return pixels[(size_t(y) * width + x) * channels + c]; }
};

struct ImageInfo {
    int width = 0, height = 0, channels = 0;
    bool linear = true;  ///< false when the file stores sRGB-encoded integers
};

/// Reads only the header (cheap validation of sizes).
StatusOr<ImageInfo> ReadImageInfo(const std::filesystem::path& path);

/// Reads an image as linear float; NOT_FOUND / INVALID_ARGUMENT name the file.
StatusOr<Image> ReadImage(const std::filesystem::path& path);

/// Reads a mask: one channel of 0/1 (first channel of the file, > 127/255 = 1).
StatusOr<Image> ReadMask(const std::filesystem::path& path);

/// Writes an OpenEXR file (half or float channels; names R, G, B, A / Y), atomically.
Status WriteExr(const std::filesystem::path& path, const Image& image, bool half = true);

/// Writes an 8-bit PNG; colour channels are sRGB-encoded and clamped unless `raw` (for masks).
Status WritePng(const std::filesystem::path& path, const Image& image, bool raw = false);

/// The colour channels alone (RGB of RGB(A); a one-channel image's value in all three): renders
/// carry coverage in alpha, which a picture of them must not show.
Image ColourChannels(const Image& image);

float SrgbToLinear(float c);
float LinearToSrgb(float c);

}  // namespace groomlight::capture
