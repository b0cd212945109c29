// Direction sampling shared by the renderer and the stage-1 path cache, so that both draw the
// same random numbers in the same order for the same event.
#pragma once

#include <algorithm>
#include <cmath>

#include "core/base/rng.h"
#include "core/base/vec.h"

namespace groomlight::render {

/// Cosine-weighted direction about the unit normal n; `pdf` gets its solid-angle density.
/// Draws two floats, the azimuth's first (the order the renderer has always used).
inline Vec3f SampleCosineHemisphere(const Vec3f& n, Pcg32& rng, float& pdf) {
    constexpr float kPiF = 3.14159265358979f;
    float u1 = rng.NextFloat();
    float u0 = rng.NextFloat();
    float r = std::sqrt(u0), phi = 2 * kPiF * u1;
    float x = r * std::cos(phi), y = r * std::sin(phi), z = std::sqrt(std::max(0.f, 1 - u0));
    Vec3f a = std::abs(n.x) < 0.9f ? Vec3f(1, 0, 0) : Vec3f(0, 1, 0);
    Vec3f b1 = Normalize(Cross(a, n)), b2 = Cross(n, b1);
    pdf = z / kPiF;
    return b1 * x + b2 * y + n * z;
}

}  // namespace groomlight::render
