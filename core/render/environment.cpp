#include "core/render/environment.h"

#include <algorithm>
#include <cmath>

#include "core/base/strings.h"

namespace groomlight::render {
namespace {
constexpr float kPiF = 3.14159265358979f;

float Lum(float r, float g, float b) { return 0.2126f * r + 0.7152f * g + 0.0722f * b; }

// Index i with cdf[i] <= u < cdf[i+1], and the fractional offset inside it.
size_t FindInterval(const float* cdf, size_t n, float u, float& frac) {
    size_t i = size_t(std::upper_bound(cdf, cdf + n + 1, u) - cdf);
    i = std::clamp<size_t>(i, 1, n) - 1;
    float width = cdf[i + 1] - cdf[i];
    frac = width > 0 ? std::clamp((u - cdf[i]) / width, 0.f, 1.f) : 0.5f;
    return i;
}
}  // namespace

Environment Environment::Constant(const Vec3f& rgb) {
    capture::Image img(4, 2, 3);
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 4; ++x) {
            img.at(x, y, 0) = rgb.x;
            img.at(x, y, 1) = rgb.y;
            img.at(x, y, 2) = rgb.z;
        }
    return *FromImage(std::move(img));
}

StatusOr<Environment> Environment::Load(const std::filesystem::path& path, float rotation_degrees, float scale) {
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image img, capture::ReadImage(path));
    if (img.width < 2 * img.height - 1 || img.width > 2 * img.height + 1) {
        return absl::InvalidArgumentError(StrCat("environment '", path.string(),
                                                 "': expected a 2:1 lat-long image, got ", img.width, "x", img.height));
    }
    return FromImage(std::move(img), rotation_degrees, scale);
}

Environment Environment::WithRotation(float rotation_degrees) const {
    Environment env = *this;
    float rot = rotation_degrees * kPiF / 180.f;
    env.cos_rot_ = std::cos(rot);
    env.sin_rot_ = std::sin(rot);
    return env;
}

StatusOr<Environment> Environment::FromImage(capture::Image image, float rotation_degrees, float scale) {
    if (image.channels < 3 && image.channels != 1) return absl::InvalidArgumentError("environment: need RGB or grey");
    Environment env;
    int w = image.width, h = image.height;
    env.image_ = capture::Image(w, h, 3);
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            for (int c = 0; c < 3; ++c) {
                float v = image.at(x, y, image.channels == 1 ? 0 : c) * scale;
                env.image_.at(x, y, c) = std::isfinite(v) && v > 0 ? v : 0.f;
            }
        }
    }
    float rot = rotation_degrees * kPiF / 180.f;
    env.cos_rot_ = std::cos(rot);
    env.sin_rot_ = std::sin(rot);
    env.col_cdf_.assign(size_t(h) * (w + 1), 0.f);
    env.row_weight_.assign(size_t(h), 0.f);
    env.row_cdf_.assign(size_t(h) + 1, 0.f);
    for (int y = 0; y < h; ++y) {
        float sin_theta = std::sin(kPiF * (y + 0.5f) / h);
        float* cdf = &env.col_cdf_[size_t(y) * (w + 1)];
        for (int x = 0; x < w; ++x) {
            // A small floor keeps every direction sampleable, so MIS never divides by zero.
            float wgt =
                (Lum(env.image_.at(x, y, 0), env.image_.at(x, y, 1), env.image_.at(x, y, 2)) + 1e-6f) * sin_theta;
            cdf[x + 1] = cdf[x] + wgt;
        }
        env.row_weight_[size_t(y)] = cdf[w];
        for (int x = 1; x <= w; ++x) cdf[x] = cdf[w] > 0 ? cdf[x] / cdf[w] : float(x) / w;
        env.row_cdf_[size_t(y) + 1] = env.row_cdf_[size_t(y)] + env.row_weight_[size_t(y)];
    }
    env.total_ = env.row_cdf_[size_t(h)];
    for (float& c : env.row_cdf_) c = env.total_ > 0 ? c / env.total_ : 0.f;
    return env;
}

Vec2f Environment::ToUv(const Vec3f& d) const {
    // Rotate the direction by -rotation about +y into map space.
    float x = cos_rot_ * d.x - sin_rot_ * d.z, z = sin_rot_ * d.x + cos_rot_ * d.z;
    float u = 0.5f + std::atan2(x, -z) / (2 * kPiF);
    float v = std::acos(std::clamp(d.y, -1.f, 1.f)) / kPiF;
    return {u - std::floor(u), std::clamp(v, 0.f, 1.f)};
}

Vec3f Environment::FromUv(float u, float v) const {
    float phi = (u - 0.5f) * 2 * kPiF, theta = v * kPiF;
    float s = std::sin(theta);
    float x = s * std::sin(phi), z = -s * std::cos(phi), y = std::cos(theta);
    return {cos_rot_ * x + sin_rot_ * z, y, -sin_rot_ * x + cos_rot_ * z};
}

Vec3f Environment::Radiance(const Vec3f& direction) const {
    Vec2f uv = ToUv(direction);
    int x = std::min(int(uv.x * image_.width), image_.width - 1);
    int y = std::min(int(uv.y * image_.height), image_.height - 1);
    return {image_.at(x, y, 0), image_.at(x, y, 1), image_.at(x, y, 2)};
}

Environment::Sample Environment::SampleDirection(float u0, float u1) const {
    int w = image_.width, h = image_.height;
    float fy, fx;
    size_t row = FindInterval(row_cdf_.data(), size_t(h), u1, fy);
    size_t col = FindInterval(&col_cdf_[row * (w + 1)], size_t(w), u0, fx);
    float u = (float(col) + fx) / w, v = (float(row) + fy) / h;
    Sample s;
    s.direction = FromUv(u, v);
    s.radiance = {image_.at(int(col), int(row), 0), image_.at(int(col), int(row), 1), image_.at(int(col), int(row), 2)};
    s.pdf = Pdf(s.direction);
    return s;
}

float Environment::Pdf(const Vec3f& direction) const {
    if (!(total_ > 0)) return 0;
    Vec2f uv = ToUv(direction);
    int w = image_.width, h = image_.height;
    int x = std::min(int(uv.x * w), w - 1), y = std::min(int(uv.y * h), h - 1);
    // The density is constant in (u, v) inside a texel; convert with the direction's own sin.
    float sin_theta = std::sqrt(std::max(0.f, 1.f - direction.y * direction.y));
    if (sin_theta <= 1e-7f) return 0;
    const float* cdf = &col_cdf_[size_t(y) * (w + 1)];
    float p_row = row_weight_[size_t(y)] / total_;
    float p_col = cdf[x + 1] - cdf[x];
    // Density in (u, v) is p_row p_col w h; d(omega) = 2 pi^2 sin(theta) du dv.
    return p_row * p_col * float(w) * float(h) / (2 * kPiF * kPiF * sin_theta);
}

}  // namespace groomlight::render
