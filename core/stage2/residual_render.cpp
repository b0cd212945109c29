#include "core/stage2/residual_render.h"

#include <algorithm>

#include <tbb/parallel_for.h>

#include "core/base/strings.h"
#include "core/splat/rasterizer.h"
#include "core/stage2/light_visibility.h"

namespace groomlight::stage2 {

StatusOr<capture::Image> RenderResidual(const ResidualModel& model, const geometry::StrandSet& strands, double radius,
                                        const capture::Camera& camera, const ResidualLighting& lighting,
                                        const render::HairScene* scene) {
    splat::StrandGaussians set = splat::BuildStrandGaussians(strands, radius, model.config().gaussian_options());
    if (set.num_strands() != model.num_strands())
        return absl::InvalidArgumentError(StrCat("residual: the model has ", model.num_strands(),
                                                 " carrying strands but this groom gives ", set.num_strands(),
                                                 " (a different groom needs the strand mapping)"));
    splat::CompositingWeights w = splat::ComputeCompositingWeights(set, camera);
    std::vector<Vec3f> colors(set.gaussians.size());
    Vec3d eye = camera.Position();
    std::vector<std::vector<float>> light_vis;
    std::vector<float> env_vis;
    std::vector<splat::ShCell> env_cells;
    if (scene)
        for (const capture::PointLight& l : lighting.point_lights)
            light_vis.push_back(PointLightVisibility(*scene, set, l.position));
    if (lighting.environment) {
        env_cells = splat::ProjectEnvironmentCells(*lighting.environment);
        if (scene) env_vis = EnvironmentVisibility(*scene, set, *lighting.environment);
    }
    tbb::parallel_for(size_t(0), set.gaussians.size(), [&](size_t i) {
        Vec3d c;
        for (size_t k = 0; k < lighting.point_lights.size(); ++k)
            c += model.PointLightColor(set.gaussians[i], eye, lighting.point_lights[k]) *
                (scene ? double(light_vis[k][i]) : 1.0);
        if (lighting.environment)
            c += model.EnvironmentColor(set.gaussians[i], eye, FibreEnvironmentSh(env_cells, set.gaussians[i].axis)) *
                (scene ? double(env_vis[i]) : 1.0);
        colors[i] = Vec3f(c);
    });
    return splat::Composite(w, colors);
}

void AddResidual(capture::Image& image, const capture::Image& residual) {
    for (size_t p = 0, n = size_t(image.width) * size_t(image.height); p < n; ++p)
        for (size_t c = 0; c < 3; ++c) {
            float& v = image.pixels[p * size_t(image.channels) + c];
            v = std::max(0.f, v + residual.pixels[3 * p + c]);  // radiance is never negative
        }
}

}  // namespace groomlight::stage2
