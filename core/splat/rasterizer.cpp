#include "core/splat/rasterizer.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

namespace groomlight::splat {

std::vector<ProjectedGaussian> ProjectGaussians(const StrandGaussians& set, const capture::Camera& cam) {
    std::vector<ProjectedGaussian> out(set.gaussians.size());
    tbb::parallel_for(size_t(0), set.gaussians.size(), [&](size_t i) {
        const Gaussian3D& g = set.gaussians[i];
        ProjectedGaussian& p = out[i];
        Vec3d t = cam.WorldToCamera(Vec3d(g.mean));
        if (!(t.z > 0.01)) return;  // near plane (gsplat's 0.01)
        auto px = cam.Project(Vec3d(g.mean));
        if (!px) return;
        // World covariance sigma_r^2 I + (sigma_l^2 - sigma_r^2) a a^T, rotated into the camera.
        double sr2 = double(g.sigma_radial) * g.sigma_radial, sl2 = double(g.sigma_long) * g.sigma_long;
        Vec3d a(g.axis);
        Vec3d ac(cam.R[0][0] * a.x + cam.R[0][1] * a.y + cam.R[0][2] * a.z,
                 cam.R[1][0] * a.x + cam.R[1][1] * a.y + cam.R[1][2] * a.z,
                 cam.R[2][0] * a.x + cam.R[2][1] * a.y + cam.R[2][2] * a.z);
        double S[3][3];
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) S[r][c] = (r == c ? sr2 : 0.0) + (sl2 - sr2) * ac[size_t(r)] * ac[size_t(c)];
        // EWA: J S J^T with J the pinhole Jacobian at the mean.
        double J[2][3] = {{cam.fx / t.z, 0, -cam.fx * t.x / (t.z * t.z)},
                          {0, cam.fy / t.z, -cam.fy * t.y / (t.z * t.z)}};
        double C[2][2] = {{0, 0}, {0, 0}};
        for (int r = 0; r < 2; ++r)
            for (int c = 0; c < 2; ++c)
                for (int k = 0; k < 3; ++k)
                    for (int l = 0; l < 3; ++l) C[r][c] += J[r][k] * S[k][l] * J[c][l];
        double det0 = C[0][0] * C[1][1] - C[0][1] * C[0][1];
        C[0][0] += kDilation;
        C[1][1] += kDilation;
        double det = C[0][0] * C[1][1] - C[0][1] * C[0][1];
        if (!(det > 0)) return;
        // Antialiased opacity: the dilation spreads the same coverage over a larger footprint.
        double opacity = g.opacity * std::sqrt(std::max(0.0, det0) / det);
        if (!(opacity * 1.0 >= kMinAlpha)) return;
        p.x = float(px->x);
        p.y = float(px->y);
        p.conic[0] = float(C[1][1] / det);
        p.conic[1] = float(-C[0][1] / det);
        p.conic[2] = float(C[0][0] / det);
        p.opacity = float(opacity);
        p.depth = float(t.z);
        // alpha >= 1/255 needs a Mahalanobis distance below sqrt(2 ln(255 opacity)) < 3.33; its
        // ellipse lies inside +-3.33 sqrt(C_xx) by +-3.33 sqrt(C_yy).
        double rx = std::ceil(3.33 * std::sqrt(C[0][0])), ry = std::ceil(3.33 * std::sqrt(C[1][1]));
        p.x0 = std::max(0, int(std::floor(px->x - rx)));
        p.x1 = std::min(cam.width - 1, int(std::ceil(px->x + rx)));
        p.y0 = std::max(0, int(std::floor(px->y - ry)));
        p.y1 = std::min(cam.height - 1, int(std::ceil(px->y + ry)));
        p.visible = p.x0 <= p.x1 && p.y0 <= p.y1;
    });
    return out;
}

size_t CompositingWeights::bytes() const {
    return pixel_begin.size() * 4 + gaussian.size() * 4 + weight.size() * 4 + transmittance.size() * 4;
}

CompositingWeights ComputeCompositingWeights(const StrandGaussians& set, const capture::Camera& cam) {
    std::vector<ProjectedGaussian> proj = ProjectGaussians(set, cam);
    const int tw = (cam.width + kTileSize - 1) / kTileSize, th = (cam.height + kTileSize - 1) / kTileSize;
    // Bin every Gaussian into the tiles its bounds touch (ids ascending within a tile).
    std::vector<std::vector<uint32_t>> tiles(size_t(tw) * size_t(th));
    for (uint32_t i = 0; i < proj.size(); ++i) {
        const ProjectedGaussian& p = proj[i];
        if (!p.visible) continue;
        for (int ty = p.y0 / kTileSize; ty <= p.y1 / kTileSize; ++ty)
            for (int tx = p.x0 / kTileSize; tx <= p.x1 / kTileSize; ++tx) tiles[size_t(ty) * tw + tx].push_back(i);
    }
    struct PixelList {
        std::vector<uint32_t> ids;
        std::vector<float> w;
        float T = 1;
    };
    std::vector<PixelList> pixels(size_t(cam.width) * size_t(cam.height));
    tbb::parallel_for(size_t(0), tiles.size(), [&](size_t tile) {
        std::vector<uint32_t>& list = tiles[tile];
        // Front to back by centre depth; ties by id, so the order is total and deterministic.
        std::sort(list.begin(), list.end(), [&](uint32_t a, uint32_t b) {
            return proj[a].depth < proj[b].depth || (proj[a].depth == proj[b].depth && a < b);
        });
        int tx = int(tile % size_t(tw)), ty = int(tile / size_t(tw));
        for (int y = ty * kTileSize; y < std::min(cam.height, (ty + 1) * kTileSize); ++y) {
            for (int x = tx * kTileSize; x < std::min(cam.width, (tx + 1) * kTileSize); ++x) {
                PixelList& pl = pixels[size_t(y) * cam.width + x];
                float T = 1;
                for (uint32_t id : list) {
                    const ProjectedGaussian& g = proj[id];
                    if (x < g.x0 || x > g.x1 || y < g.y0 || y > g.y1) continue;
                    float alpha = GaussianAlpha(g, float(x), float(y));
                    if (alpha < kMinAlpha) continue;
                    float T_next = T * (1 - alpha);
                    if (T_next < kMinTransmittance) break;
                    pl.ids.push_back(id);
                    pl.w.push_back(alpha * T);
                    T = T_next;
                }
                pl.T = T;
            }
        }
    });
    CompositingWeights out;
    out.width = cam.width;
    out.height = cam.height;
    out.transmittance.resize(pixels.size());
    size_t total = 0;
    for (const PixelList& pl : pixels) total += pl.ids.size();
    out.gaussian.reserve(total);
    out.weight.reserve(total);
    out.pixel_begin.reserve(pixels.size() + 1);
    for (size_t p = 0; p < pixels.size(); ++p) {
        out.gaussian.insert(out.gaussian.end(), pixels[p].ids.begin(), pixels[p].ids.end());
        out.weight.insert(out.weight.end(), pixels[p].w.begin(), pixels[p].w.end());
        out.transmittance[p] = pixels[p].T;
        out.pixel_begin.push_back(uint32_t(out.gaussian.size()));
    }
    return out;
}

capture::Image Composite(const CompositingWeights& w, const std::vector<Vec3f>& colors) {
    capture::Image img(w.width, w.height, 3);
    for (size_t p = 0; p + 1 < w.pixel_begin.size(); ++p) {
        Vec3f c(0, 0, 0);
        for (uint32_t k = w.pixel_begin[p]; k < w.pixel_begin[p + 1]; ++k) c += colors[w.gaussian[k]] * w.weight[k];
        for (size_t ch = 0; ch < 3; ++ch) img.pixels[3 * p + ch] = c[ch];
    }
    return img;
}

}  // namespace groomlight::splat
