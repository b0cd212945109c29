// Forward-mode dual numbers with N partial derivatives: value + sum_i d_i eps_i. The hair BSDF is
// templated on its scalar, so evaluating it on Dual<N> yields exact derivatives with respect to
// whichever inputs were seeded (stage 1 seeds sigma_a, beta_m, beta_n, alpha, eta, rotations).
//
// Comparisons look at values only, so branches follow the primal computation. Functions with
// infinite derivatives at the edge of their domain (sqrt at 0, asin at +-1) are guarded in the
// Safe* helpers: the derivative is zeroed exactly where the value is clamped.
#pragma once

#include <array>
#include <cmath>

namespace groomlight::bsdf {

template <int N>
struct Dual {
    double v = 0;
    std::array<double, N> d{};

    Dual() = default;
    Dual(double value) : v(value) {}  // NOLINT: implicit from constants, like a scalar
    static Dual Variable(double value, int index) {
        Dual x(value);
        x.d[size_t(index)] = 1;
        return x;
    }

    Dual operator-() const {
        Dual r;
        r.v = -v;
        for (int i = 0; i < N; ++i) r.d[i] = -d[i];
        return r;
    }
    Dual& operator+=(const Dual& o) {
        v += o.v;
        for (int i = 0; i < N; ++i) d[i] += o.d[i];
        return *this;
    }
    Dual& operator-=(const Dual& o) {
        v -= o.v;
        for (int i = 0; i < N; ++i) d[i] -= o.d[i];
        return *this;
    }
    Dual& operator*=(const Dual& o) {
        for (int i = 0; i < N; ++i) d[i] = d[i] * o.v + v * o.d[i];
        v *= o.v;
        return *this;
    }
    Dual& operator/=(const Dual& o) {
        double inv = 1.0 / o.v;
        for (int i = 0; i < N; ++i) d[i] = (d[i] - v * inv * o.d[i]) * inv;
        v *= inv;
        return *this;
    }
};

template <int N>
Dual<N> operator+(Dual<N> a, const Dual<N>& b) {
    return a += b;
}
template <int N>
Dual<N> operator-(Dual<N> a, const Dual<N>& b) {
    return a -= b;
}
template <int N>
Dual<N> operator*(Dual<N> a, const Dual<N>& b) {
    return a *= b;
}
template <int N>
Dual<N> operator/(Dual<N> a, const Dual<N>& b) {
    return a /= b;
}
template <int N>
Dual<N> operator+(Dual<N> a, double b) {
    a.v += b;
    return a;
}
template <int N>
Dual<N> operator+(double a, Dual<N> b) {
    b.v += a;
    return b;
}
template <int N>
Dual<N> operator-(Dual<N> a, double b) {
    a.v -= b;
    return a;
}
template <int N>
Dual<N> operator-(double a, const Dual<N>& b) {
    return -b + a;
}
template <int N>
Dual<N> operator*(Dual<N> a, double b) {
    a.v *= b;
    for (auto& x : a.d) x *= b;
    return a;
}
template <int N>
Dual<N> operator*(double a, Dual<N> b) {
    return b * a;
}
template <int N>
Dual<N> operator/(Dual<N> a, double b) {
    return a * (1.0 / b);
}
template <int N>
Dual<N> operator/(double a, const Dual<N>& b) {
    return Dual<N>(a) / b;
}

template <int N>
bool operator<(const Dual<N>& a, const Dual<N>& b) {
    return a.v < b.v;
}
template <int N>
bool operator>(const Dual<N>& a, const Dual<N>& b) {
    return a.v > b.v;
}
template <int N>
bool operator<=(const Dual<N>& a, const Dual<N>& b) {
    return a.v <= b.v;
}
template <int N>
bool operator>=(const Dual<N>& a, const Dual<N>& b) {
    return a.v >= b.v;
}
template <int N>
bool operator<(const Dual<N>& a, double b) {
    return a.v < b;
}
template <int N>
bool operator>(const Dual<N>& a, double b) {
    return a.v > b;
}
template <int N>
bool operator<=(const Dual<N>& a, double b) {
    return a.v <= b;
}
template <int N>
bool operator>=(const Dual<N>& a, double b) {
    return a.v >= b;
}
template <int N>
bool operator==(const Dual<N>& a, double b) {
    return a.v == b;
}
template <int N>
bool operator!=(const Dual<N>& a, double b) {
    return a.v != b;
}

namespace detail {
// Chain rule: f(x) with f'(x) = slope.
template <int N>
Dual<N> Apply(const Dual<N>& x, double value, double slope) {
    Dual<N> r(value);
    for (int i = 0; i < N; ++i) r.d[i] = slope * x.d[i];
    return r;
}
}  // namespace detail

template <int N>
Dual<N> exp(const Dual<N>& x) {
    double e = std::exp(x.v);
    return detail::Apply(x, e, e);
}
template <int N>
Dual<N> log(const Dual<N>& x) {
    return detail::Apply(x, std::log(x.v), 1.0 / x.v);
}
template <int N>
Dual<N> sqrt(const Dual<N>& x) {
    double s = std::sqrt(x.v);
    return detail::Apply(x, s, 0.5 / s);
}
template <int N>
Dual<N> sin(const Dual<N>& x) {
    return detail::Apply(x, std::sin(x.v), std::cos(x.v));
}
template <int N>
Dual<N> cos(const Dual<N>& x) {
    return detail::Apply(x, std::cos(x.v), -std::sin(x.v));
}
template <int N>
Dual<N> sinh(const Dual<N>& x) {
    return detail::Apply(x, std::sinh(x.v), std::cosh(x.v));
}
template <int N>
Dual<N> asin(const Dual<N>& x) {
    return detail::Apply(x, std::asin(x.v), 1.0 / std::sqrt(1 - x.v * x.v));
}
template <int N>
Dual<N> abs(const Dual<N>& x) {
    return x.v < 0 ? -x : x;
}
template <int N>
Dual<N> atan2(const Dual<N>& y, const Dual<N>& x) {
    double r2 = x.v * x.v + y.v * y.v;
    Dual<N> r(std::atan2(y.v, x.v));
    if (r2 > 0)
        for (int i = 0; i < N; ++i) r.d[i] = (x.v * y.d[i] - y.v * x.d[i]) / r2;
    return r;
}

/// x as a Dual<N> whose derivative slots offset..offset+M-1 are x's: a quantity that depends on
/// only M of N parameters is computed on the narrow type and widened at the end.
template <int N, int M>
Dual<N> Widen(const Dual<M>& x, int offset) {
    static_assert(M <= N);
    Dual<N> r(x.v);
    for (int i = 0; i < M; ++i) r.d[size_t(offset + i)] = x.d[size_t(i)];
    return r;
}

/// Value of a scalar or dual number, for branching and for output.
inline double Value(double x) { return x; }
inline float Value(float x) { return x; }
template <int N>
double Value(const Dual<N>& x) {
    return x.v;
}

template <typename T>
struct IsDual {
    static constexpr bool value = false;
};
template <int N>
struct IsDual<Dual<N>> {
    static constexpr bool value = true;
};

inline bool IsFiniteScalar(double x) { return std::isfinite(x); }
template <int N>
bool IsFiniteScalar(const Dual<N>& x) {
    if (!std::isfinite(x.v)) return false;
    for (double g : x.d)
        if (!std::isfinite(g)) return false;
    return true;
}

}  // namespace groomlight::bsdf
