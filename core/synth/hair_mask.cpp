#include "core/synth/hair_mask.h"

#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace groomlight::synth {

capture::Image RasterizeHairMask(const geometry::StrandSet& strands, const render::HairScene* head_only,
                                 const capture::Camera& camera, const capture::Image* coverage) {
    capture::Image mask(camera.width, camera.height, 1);
    Vec3d eye = camera.Position();
    std::vector<std::vector<uint32_t>> hits(strands.num_strands());
    // Strands in parallel, pixels written afterwards in strand order (deterministic).
    tbb::parallel_for(tbb::blocked_range<size_t>(0, strands.num_strands()), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t s = r.begin(); s < r.end(); ++s) {
            for (uint32_t p = strands.offsets[s]; p + 1 < strands.offsets[s + 1]; ++p) {
                Vec3d a(strands.points[p]), b(strands.points[p + 1]);
                auto pa = camera.Project(a), pb = camera.Project(b);
                if (!pa || !pb) continue;
                // Quarter-pixel steps along the projected segment.
                int steps = 1 + int(std::ceil(4 * std::hypot(pb->x - pa->x, pb->y - pa->y)));
                for (int i = 0; i <= steps; ++i) {
                    double t = double(i) / steps;
                    Vec3d q = a * (1 - t) + b * t;
                    auto px = camera.Project(q);
                    if (!px) continue;
                    int x = int(std::lround(px->x)), y = int(std::lround(px->y));
                    if (x < 0 || y < 0 || x >= camera.width || y >= camera.height) continue;
                    if (head_only) {
                        Vec3d to = q - eye;
                        double d = Length(to);
                        if (head_only->Occluded(Vec3f(eye), Vec3f(to / d), 0.f, float(d * (1 - 1e-4)))) continue;
                    }
                    hits[s].push_back(uint32_t(y) * uint32_t(camera.width) + uint32_t(x));
                }
            }
        }
    });
    for (const auto& list : hits)
        for (uint32_t pixel : list) mask.pixels[pixel] = 1.f;
    if (coverage) {
        for (int y = 0; y < camera.height; ++y)
            for (int x = 0; x < camera.width; ++x)
                if (coverage->at(x, y, 3) > 0) mask.at(x, y, 0) = 1.f;
    }
    return mask;
}

}  // namespace groomlight::synth
