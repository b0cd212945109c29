#include "core/splat/sh.h"

#include <algorithm>
#include <cmath>

#include "core/render/environment.h"

namespace groomlight::splat {

int ShBand(int index) {
    int l = 0;
    while ((l + 1) * (l + 1) <= index) ++l;
    return l;
}

void EvalSh(int degree, const Vec3d& d, double* out) {
    const double x = d.x, y = d.y, z = d.z;
    out[0] = 0.28209479177387814;
    if (degree < 1) return;
    out[1] = 0.4886025119029199 * y;
    out[2] = 0.4886025119029199 * z;
    out[3] = 0.4886025119029199 * x;
    if (degree < 2) return;
    out[4] = 1.0925484305920792 * x * y;
    out[5] = 1.0925484305920792 * y * z;
    out[6] = 0.31539156525252005 * (3 * z * z - 1);
    out[7] = 1.0925484305920792 * x * z;
    out[8] = 0.5462742152960396 * (x * x - y * y);
    if (degree < 3) return;
    out[9] = 0.5900435899266435 * y * (3 * x * x - y * y);
    out[10] = 2.890611442640554 * x * y * z;
    out[11] = 0.4570457994644658 * y * (5 * z * z - 1);
    out[12] = 0.3731763325901154 * z * (5 * z * z - 3);
    out[13] = 0.4570457994644658 * x * (5 * z * z - 1);
    out[14] = 1.445305721320277 * z * (x * x - y * y);
    out[15] = 0.5900435899266435 * x * (x * x - 3 * y * y);
}

std::vector<ShCell> ProjectEnvironmentCells(const render::Environment& env, int rows) {
    const int w = env.width(), h = env.height();
    rows = std::max(1, rows);
    std::vector<ShCell> cells(size_t(rows) * size_t(2 * rows));
    // Each texel is constant radiance over its patch; the patch integral of Y_k is taken on a
    // sub-grid (at least 256 rows in all) with the exact solid angle of every sub-row, so that
    // small maps (a constant furnace of 4x2 texels) project as exactly as large ones.
    const int sub = std::max(1, (256 + h - 1) / h);
    const int W = w * sub, H = h * sub;
    double y_sh[kMaxShCount];
    for (int v = 0; v < H; ++v) {
        double d_omega = (2 * M_PI / W) * (std::cos(M_PI * v / H) - std::cos(M_PI * (v + 1) / H));
        size_t row = size_t(std::min(rows - 1, v * rows / H));
        for (int u = 0; u < W; ++u) {
            Vec3f dir = env.DirectionAt((u + 0.5f) / float(W), (v + 0.5f) / float(H));
            EvalSh(kMaxShDegree, Vec3d(dir), y_sh);
            Vec3d L(env.TexelRadiance(u / sub, v / sub));
            ShCell& cell = cells[row * size_t(2 * rows) + size_t(std::min(2 * rows - 1, u * 2 * rows / W))];
            cell.direction += Vec3d(dir) * d_omega;
            for (int k = 0; k < kMaxShCount; ++k) cell.e[size_t(k)] += L * (y_sh[k] * d_omega);
        }
    }
    for (ShCell& c : cells)
        if (LengthSquared(c.direction) > 0) c.direction = Normalize(c.direction);
    return cells;
}

std::array<Vec3d, kMaxShCount> ProjectEnvironment(const render::Environment& env) {
    std::array<Vec3d, kMaxShCount> e{};
    for (const ShCell& c : ProjectEnvironmentCells(env, 1))
        for (int k = 0; k < kMaxShCount; ++k) e[size_t(k)] += c.e[size_t(k)];
    return e;
}

}  // namespace groomlight::splat
