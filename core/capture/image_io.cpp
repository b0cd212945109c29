#include "core/capture/image_io.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include <OpenImageIO/imageio.h>

#include "core/base/strings.h"

namespace groomlight::capture {
namespace {

bool IsLinearFormat(const OIIO::ImageSpec& spec) {
    return spec.format.basetype == OIIO::TypeDesc::HALF || spec.format.basetype == OIIO::TypeDesc::FLOAT ||
        spec.format.basetype == OIIO::TypeDesc::DOUBLE;
}

StatusOr<std::unique_ptr<OIIO::ImageInput>> Open(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
        return absl::NotFoundError(StrCat("image '", path.string(), "': file not found"));
    }
    auto in = OIIO::ImageInput::open(path.string());
    if (!in) {
        return absl::InvalidArgumentError(StrCat("image '", path.string(), "': cannot decode: ", OIIO::geterror()));
    }
    const OIIO::ImageSpec& spec = in->spec();
    if (spec.width < 1 || spec.height < 1 || spec.depth > 1 || spec.nchannels < 1 || spec.nchannels > 4) {
        return absl::InvalidArgumentError(StrCat("image '", path.string(), "': header declares ", spec.width, "x",
                                                 spec.height, "x", spec.depth, " with ", spec.nchannels,
                                                 " channels; expected a 2-D image with 1 to 4 channels"));
    }
    if (spec.width > kMaxImageSide || spec.height > kMaxImageSide ||
        int64_t{spec.width} * spec.height > kMaxImagePixels) {
        return absl::ResourceExhaustedError(StrCat("image '", path.string(), "': header declares ", spec.width, "x",
                                                   spec.height, " pixels, over the limit of ", kMaxImagePixels,
                                                   " pixels (", kMaxImageSide, " per side)"));
    }
    return in;
}

Status WriteWithOiio(const std::filesystem::path& path, const Image& image, OIIO::TypeDesc format,
                     const std::vector<float>& data) {
    if (image.width <= 0 || image.height <= 0 || image.channels <= 0 ||
        data.size() != size_t(image.width) * image.height * image.channels) {
        return absl::InvalidArgumentError(StrCat("image '", path.string(), "': empty or inconsistent image"));
    }
    // Same extension so that OIIO picks the right writer; renamed into place when complete.
    std::filesystem::path tmp = path;
    tmp.replace_filename(StrCat(".", path.stem().string(), ".tmp", ::getpid(), path.extension().string()));
    auto out = OIIO::ImageOutput::create(tmp.string());
    if (!out) {
        return absl::InvalidArgumentError(StrCat("image '", path.string(), "': no writer: ", OIIO::geterror()));
    }
    OIIO::ImageSpec spec(image.width, image.height, image.channels, format);
    if (image.channels == 1) spec.channelnames = {"Y"};
    if (image.channels == 4) spec.alpha_channel = 3;
    if (!out->open(tmp.string(), spec) || !out->write_image(OIIO::TypeDesc::FLOAT, data.data()) || !out->close()) {
        std::string err = out->geterror();
        std::filesystem::remove(tmp);
        return absl::DataLossError(StrCat("image '", path.string(), "': write failed: ", err));
    }
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) return absl::DataLossError(StrCat("image '", path.string(), "': rename failed: ", ec.message()));
    return Status();
}

}  // namespace

Image ColourChannels(const Image& image) {
    Image out(image.width, image.height, 3);
    const size_t from = size_t(image.channels);
    for (size_t i = 0, n = size_t(image.width) * size_t(image.height); i < n; ++i)
        for (size_t c = 0; c < 3; ++c) out.pixels[3 * i + c] = image.pixels[from * i + std::min(c, from - 1)];
    return out;
}

float SrgbToLinear(float c) { return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f); }

float LinearToSrgb(float c) {
    c = std::clamp(c, 0.f, 1.f);
    return c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.f / 2.4f) - 0.055f;
}

StatusOr<ImageInfo> ReadImageInfo(const std::filesystem::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(auto in, Open(path));
    const OIIO::ImageSpec& spec = in->spec();
    return ImageInfo{spec.width, spec.height, spec.nchannels, IsLinearFormat(spec)};
}

StatusOr<Image> ReadImage(const std::filesystem::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(auto in, Open(path));
    const OIIO::ImageSpec& spec = in->spec();
    Image image(spec.width, spec.height, spec.nchannels);
    if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, image.pixels.data())) {
        return absl::InvalidArgumentError(
            StrCat("image '", path.string(), "': cannot decode pixels: ", in->geterror()));
    }
    bool linear = IsLinearFormat(spec);
    size_t bad = 0;
    for (size_t i = 0; i < image.pixels.size(); ++i) {
        float& v = image.pixels[i];
        if (!std::isfinite(v)) {
            ++bad;
            v = 0;
            continue;
        }
        // The alpha channel is never colour-encoded.
        if (!linear && int(i % size_t(spec.nchannels)) != spec.alpha_channel) v = SrgbToLinear(v);
    }
    if (bad) {
        return absl::InvalidArgumentError(StrCat("image '", path.string(), "': ", bad, " pixel values are NaN or Inf"));
    }
    return image;
}

StatusOr<Image> ReadMask(const std::filesystem::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(auto in, Open(path));
    const OIIO::ImageSpec& spec = in->spec();
    std::vector<float> raw(size_t(spec.width) * spec.height);
    if (!in->read_image(0, 0, 0, 1, OIIO::TypeDesc::FLOAT, raw.data())) {
        return absl::InvalidArgumentError(StrCat("mask '", path.string(), "': cannot decode pixels: ", in->geterror()));
    }
    Image mask(spec.width, spec.height, 1);
    for (size_t i = 0; i < raw.size(); ++i) mask.pixels[i] = raw[i] > 127.5f / 255.f ? 1.f : 0.f;
    return mask;
}

Status WriteExr(const std::filesystem::path& path, const Image& image, bool half) {
    return WriteWithOiio(path, image, half ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::FLOAT, image.pixels);
}

Status WritePng(const std::filesystem::path& path, const Image& image, bool raw) {
    std::vector<float> encoded = image.pixels;
    for (size_t i = 0; i < encoded.size(); ++i) {
        bool alpha = image.channels == 4 && i % 4 == 3;
        encoded[i] = (raw || alpha) ? std::clamp(encoded[i], 0.f, 1.f) : LinearToSrgb(encoded[i]);
    }
    return WriteWithOiio(path, image, OIIO::TypeDesc::UINT8, encoded);
}

}  // namespace groomlight::capture
