// The fibre shading frame and its rotation correctives. Stage 1 rotates the frame {t, b, n} by a
// Rodrigues vector r (axis r/|r|, angle |r|) to absorb tangent errors of reconstructed strands;
// templated so that a Dual scalar carries d/dr.
#pragma once

#include <cmath>

#include "core/base/vec.h"
#include "core/bsdf/dual.h"

namespace groomlight::bsdf {

/// The rotation by the Rodrigues vector r: v -> v + a (r x v) + b r x (r x v), a = sin|r|/|r|,
/// b = (1 - cos|r|)/|r|^2, with a and b computed once for every vector it rotates. Uses the
/// Taylor series near r = 0 so values and derivatives stay exact at the identity, where the
/// optimisation starts.
template <typename T>
struct RodriguesRotation {
    Vec3<T> r;
    T a, b;

    explicit RodriguesRotation(const Vec3<T>& rv) : r(rv) {
        using std::cos;
        using std::sin;
        using std::sqrt;
        T theta2 = Dot(r, r);
        if (Value(theta2) < 1e-8) {
            a = 1.0 - theta2 / 6.0;
            b = 0.5 - theta2 / 24.0;
        } else {
            T theta = sqrt(theta2);
            a = sin(theta) / theta;
            b = (1.0 - cos(theta)) / theta2;
        }
    }
    Vec3<T> operator()(const Vec3<T>& v) const {
        Vec3<T> c = Cross(r, v);
        return v + c * a + Cross(r, c) * b;
    }
};

template <typename T>
Vec3<T> RotateRodrigues(const Vec3<T>& r, const Vec3<T>& v) {
    return RodriguesRotation<T>(r)(v);
}

/// Right-handed fibre frame: x = tangent (root to tip), z = shading normal, y = z x x.
template <typename T>
struct HairFrame {
    Vec3<T> x, y, z;

    Vec3<T> ToLocal(const Vec3<T>& w) const { return {Dot(w, x), Dot(w, y), Dot(w, z)}; }
    Vec3<T> FromLocal(const Vec3<T>& l) const { return x * l.x + y * l.y + z * l.z; }

    /// The frame rotated rigidly by the Rodrigues vector r.
    HairFrame Rotated(const Vec3<T>& r) const {
        RodriguesRotation<T> rotate(r);
        return {rotate(x), rotate(y), rotate(z)};
    }

    /// Builds the frame from a tangent and an approximate normal (made orthogonal to it).
    static HairFrame FromTangentNormal(const Vec3<T>& tangent, const Vec3<T>& normal) {
        Vec3<T> t = Normalize(tangent);
        Vec3<T> n = normal - t * Dot(normal, t);
        n = Normalize(n);
        return {t, Cross(n, t), n};
    }
};

}  // namespace groomlight::bsdf
