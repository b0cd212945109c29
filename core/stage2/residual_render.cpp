#include "core/stage2/residual_render.h"

#include <tbb/parallel_for.h>

#include "core/base/strings.h"
#include "core/splat/rasterizer.h"

namespace groomlight::stage2 {

StatusOr<capture::Image> RenderResidual(const ResidualModel& model, const geometry::StrandSet& strands, double radius,
                                        const capture::Camera& camera, const ResidualLighting& lighting) {
    splat::StrandGaussians set = splat::BuildStrandGaussians(strands, radius, model.config().gaussian_options());
    if (set.num_strands() != model.num_strands())
        return absl::InvalidArgumentError(StrCat("residual: the model has ", model.num_strands(), " carrying strands but this groom gives ",
                                                 set.num_strands(), " (a different groom needs the strand mapping)"));
    splat::CompositingWeights w = splat::ComputeCompositingWeights(set, camera);
    std::vector<Vec3f> colors(set.gaussians.size());
    Vec3d eye = camera.Position();
    tbb::parallel_for(size_t(0), set.gaussians.size(), [&](size_t i) {
        Vec3d c;
        for (const capture::PointLight& l : lighting.point_lights) c += model.PointLightColor(set.gaussians[i], eye, l);
        if (lighting.environment_sh) c += model.EnvironmentColor(set.gaussians[i], eye, *lighting.environment_sh);
        colors[i] = Vec3f(c);
    });
    return splat::Composite(w, colors);
}

void AddResidual(capture::Image& image, const capture::Image& residual) {
    for (size_t p = 0, n = size_t(image.width) * size_t(image.height); p < n; ++p)
        for (size_t c = 0; c < 3; ++c) image.pixels[p * size_t(image.channels) + c] += residual.pixels[3 * p + c];
}

}  // namespace groomlight::stage2
