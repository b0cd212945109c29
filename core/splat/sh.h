// Real spherical harmonics up to degree 3 (16 functions, orthonormal on the sphere), the basis
// of stage 2's view and light lobes, and the projection of a lat-long environment onto it
// (reference/gaussians_diffrender.md section 6: exact for a degree <= 3 response).
#pragma once

#include <array>
#include <vector>

#include "core/base/vec.h"

namespace groomlight::render {
class Environment;
}

namespace groomlight::splat {

inline constexpr int kMaxShDegree = 3;
inline constexpr int kMaxShCount = 16;

/// Number of functions of degrees 0..degree: (degree + 1)^2.
constexpr int ShCount(int degree) { return (degree + 1) * (degree + 1); }
/// Degree l of basis index j = l (l + 1) + m.
int ShBand(int index);

/// Y_j(d) for j < ShCount(degree) of a unit direction d; entries past that are left untouched.
void EvalSh(int degree, const Vec3d& d, double* out);

/// E_k = integral of L(w) Y_k(w) dw per channel, k < 16, by the exact per-row solid angle of the
/// map's own texels (the environment's direction mapping and rotation).
std::array<Vec3d, kMaxShCount> ProjectEnvironment(const render::Environment& environment);

/// The same projection split over a coarse lat-long grid of `rows` x 2 `rows` cells: each cell's
/// share of E_k and its mean direction. A response with a direction-dependent weight (a fibre's
/// cos theta_i) projects as sum_cells weight(direction) x share, exact where the weight is
/// constant over a cell.
struct ShCell {
    Vec3d direction;
    std::array<Vec3d, kMaxShCount> e{};
};
std::vector<ShCell> ProjectEnvironmentCells(const render::Environment& environment, int rows = 32);

}  // namespace groomlight::splat
