// Small fixed-size vectors templated on the scalar type, so that geometry, the BSDF and its
// dual-number derivatives share one set of operations (pbrt-v4's Vector3 does the same).
#pragma once

#include <cmath>
#include <cstddef>

namespace groomlight {

template <typename T>
struct Vec2 {
    T x{}, y{};
    Vec2() = default;
    Vec2(T x_, T y_) : x(x_), y(y_) {}
    T& operator[](size_t i) { return i == 0 ? x : y; }
    const T& operator[](size_t i) const { return i == 0 ? x : y; }
};

template <typename T>
struct Vec3 {
    T x{}, y{}, z{};
    Vec3() = default;
    Vec3(T x_, T y_, T z_) : x(x_), y(y_), z(z_) {}
    template <typename U>
    explicit Vec3(const Vec3<U>& o) : x(T(o.x)), y(T(o.y)), z(T(o.z)) {}
    T& operator[](size_t i) { return i == 0 ? x : (i == 1 ? y : z); }
    const T& operator[](size_t i) const { return i == 0 ? x : (i == 1 ? y : z); }
    Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
    Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
    Vec3 operator-() const { return {-x, -y, -z}; }
    Vec3 operator*(const T& s) const { return {x * s, y * s, z * s}; }
    Vec3 operator/(const T& s) const { return {x / s, y / s, z / s}; }
    Vec3& operator+=(const Vec3& o) {
        x += o.x;
        y += o.y;
        z += o.z;
        return *this;
    }
    Vec3& operator-=(const Vec3& o) {
        x -= o.x;
        y -= o.y;
        z -= o.z;
        return *this;
    }
    Vec3& operator*=(const T& s) {
        x *= s;
        y *= s;
        z *= s;
        return *this;
    }
    bool operator==(const Vec3& o) const { return x == o.x && y == o.y && z == o.z; }
};

using Vec2f = Vec2<float>;
using Vec3f = Vec3<float>;
using Vec3d = Vec3<double>;

template <typename T>
inline Vec3<T> operator*(const T& s, const Vec3<T>& v) {
    return v * s;
}
template <typename T>
inline T Dot(const Vec3<T>& a, const Vec3<T>& b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <typename T>
inline Vec3<T> Cross(const Vec3<T>& a, const Vec3<T>& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
/// Component-wise product (RGB colours are Vec3 too).
template <typename T>
inline Vec3<T> Mul(const Vec3<T>& a, const Vec3<T>& b) {
    return {a.x * b.x, a.y * b.y, a.z * b.z};
}
template <typename T>
inline T LengthSquared(const Vec3<T>& v) {
    return Dot(v, v);
}
template <typename T>
inline T Length(const Vec3<T>& v) {
    using std::sqrt;
    return sqrt(Dot(v, v));
}
template <typename T>
inline Vec3<T> Normalize(const Vec3<T>& v) {
    return v / Length(v);
}
template <typename T>
inline Vec3<T> Min(const Vec3<T>& a, const Vec3<T>& b) {
    return {a.x < b.x ? a.x : b.x, a.y < b.y ? a.y : b.y, a.z < b.z ? a.z : b.z};
}
template <typename T>
inline Vec3<T> Max(const Vec3<T>& a, const Vec3<T>& b) {
    return {a.x > b.x ? a.x : b.x, a.y > b.y ? a.y : b.y, a.z > b.z ? a.z : b.z};
}
template <typename T>
inline bool IsFinite(const Vec3<T>& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

}  // namespace groomlight
