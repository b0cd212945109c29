// Lat-long environment light (EXR/HDR through OpenImageIO) with importance sampling by
// luminance x sin(theta). Convention: +y is up; direction (x, y, z) maps to
// u = 0.5 + atan2(x, -z) / (2 pi) (after rotation about +y), v = acos(y) / pi, row 0 at the top.
#pragma once

#include <filesystem>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/image_io.h"

namespace groomlight::render {

class Environment {
public:
    /// A constant environment of radiance `rgb` (the furnace).
    static Environment Constant(const Vec3f& rgb);
    /// Loads a lat-long map; `rotation_degrees` rotates it about +y; `scale` multiplies it.
    static StatusOr<Environment> Load(const std::filesystem::path& path, float rotation_degrees = 0, float scale = 1);
    static StatusOr<Environment> FromImage(capture::Image image, float rotation_degrees = 0, float scale = 1);
    /// The same map at another rotation about +y (as loaded with `rotation_degrees`): its sampling
    /// tables are in map space, so only the direction mapping changes. For turntables.
    Environment WithRotation(float rotation_degrees) const;

    Vec3f Radiance(const Vec3f& direction) const;

    struct Sample {
        Vec3f direction;
        Vec3f radiance;
        float pdf = 0;  ///< solid angle
    };
    Sample SampleDirection(float u0, float u1) const;
    float Pdf(const Vec3f& direction) const;

    /// The map's texels (for projections such as stage 2's SH): size, the world direction of a
    /// texel centre (rotation applied) and its radiance (scale applied).
    int width() const { return image_.width; }
    int height() const { return image_.height; }
    Vec3f DirectionAt(float u, float v) const { return FromUv(u, v); }  ///< u, v in [0, 1]
    Vec3f TexelDirection(int x, int y) const {
        return FromUv((x + 0.5f) / float(image_.width), (y + 0.5f) / float(image_.height));
    }
    Vec3f TexelRadiance(int x, int y) const { return {image_.at(x, y, 0), image_.at(x, y, 1), image_.at(x, y, 2)}; }

private:
    Vec2f ToUv(const Vec3f& d) const;
    Vec3f FromUv(float u, float v) const;

    capture::Image image_;
    float cos_rot_ = 1, sin_rot_ = 0;
    // Piecewise-constant 2-D distribution: marginal over rows, conditional per row.
    std::vector<float> row_cdf_;  // height + 1
    std::vector<float> col_cdf_;  // height x (width + 1)
    std::vector<float> row_weight_;  // unnormalised row sums
    float total_ = 0;
};

}  // namespace groomlight::render
