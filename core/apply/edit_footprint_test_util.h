// For the edit tests: where an edit shows in a render. Rendered with direct light only, a pixel
// depends on the material only where its camera rays land, so the pixels an edit may change are
// those that change when exactly the points it reaches are painted black (`reach`).
#pragma once

#include "core/geometry/head_mesh.h"
#include "core/geometry/strands.h"
#include "core/render/path_tracer.h"

namespace groomlight::apply {

struct EditFootprint {
    bool rendered = false;
    int changed = 0;  ///< pixels the edit changed
    int outside = 0;  ///< of those, pixels whose rays land on no reached point
    int unreached = 0;  ///< hair pixels whose rays land on no reached point
};

inline EditFootprint RenderEditFootprint(const geometry::StrandSet& strands, const geometry::HeadMesh& head,
                                         const render::HairMaterial& before, const render::HairMaterial& after,
                                         const render::HairMaterial& reach) {
    EditFootprint f;
    auto scene = render::HairScene::Create(strands, &head, {});
    if (!scene.ok()) return f;
    const int n = 96;
    capture::Camera cam =
        capture::Camera::LookAt("c", n, n, Vec3d(0, 1.75, 0.45), Vec3d(0, 1.55, 0), Vec3d(0, 1, 0), 40);
    render::Lighting light;
    light.point_lights = {{"key", Vec3d(0.3, 2.2, 0.8), Vec3d(2, 2, 2)}};
    render::RenderSettings rs;
    rs.spp = 2;
    rs.max_bounces = 1;
    auto i0 = render::RenderImage(**scene, before, cam, light, rs),
         i1 = render::RenderImage(**scene, after, cam, light, rs),
         ir = render::RenderImage(**scene, reach, cam, light, rs);
    if (!i0.ok() || !i1.ok() || !ir.ok()) return f;
    f.rendered = true;
    for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
            bool differs = false, reached = false;
            for (int c = 0; c < 3; ++c) {
                differs |= i1->at(x, y, c) != i0->at(x, y, c);
                reached |= ir->at(x, y, c) != i0->at(x, y, c);
            }
            f.changed += differs;
            f.outside += differs && !reached;
            f.unreached += !reached && i0->at(x, y, 3) > 0;
        }
    return f;
}

}  // namespace groomlight::apply
