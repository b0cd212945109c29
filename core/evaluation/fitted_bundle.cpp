#include "core/evaluation/fitted_bundle.h"

#include <nlohmann/json.hpp>

#include "core/apply/strand_edits.h"
#include "core/base/strings.h"
#include "core/stage1/stage1_fit.h"
#include "core/stage2/residual_render.h"

namespace groomlight::evaluation {

StatusOr<render::HairMaterial> BundleMaterial(const bundle::AssetBundle& bundle, const scene::CaptureGroom& groom) {
    render::HairMaterial material = bundle.stage1.ToMaterial(groom.map.MapPoints(groom.scene.strands));
    if (bundle.strand_absorption)
        GROOMLIGHT_RETURN_IF_ERROR(
            apply::ApplyStrandAbsorption(*bundle.strand_absorption, groom.scene.strands, material));
    return material;
}

size_t Stage1ParameterCount(const stage1::Stage1Params& p, const capture::Capture& capture, bool gains) {
    size_t n = stage1::Stage1Params::kGlobals + 3 * p.sigma_size().texels();
    if (p.rotation_size().texels() > 1) n += 3 * p.rotation_size().texels();  // a 1-texel volume is the frozen identity
    if (gains)
        for (size_t l = 0; l < capture.lights.size(); ++l) n += capture.IsTestLight(l) ? 0 : 3;
    if (stage1::HeadAlbedoIsFitted(capture)) n += 3;
    return n;
}

StatusOr<FittedBundle> LoadFittedBundle(const std::filesystem::path& dir, const scene::CaptureGroom& groom,
                                        bool with_residual) {
    GROOMLIGHT_ASSIGN_OR_RETURN(bundle::AssetBundle assets, bundle::ReadBundle(dir));
    FittedBundle b;
    b.stage1 = assets.stage1;
    b.bounces = bundle::BundleBounces(assets, b.bounces);
    if (b.stage1.num_lights() != groom.capture.lights.size())
        return absl::InvalidArgumentError(StrCat("bundle '", dir.string(), "': fitted for ", b.stage1.num_lights(),
                                                 " lights, the capture has ", groom.capture.lights.size()));
    GROOMLIGHT_ASSIGN_OR_RETURN(b.material, BundleMaterial(assets, groom));
    if (with_residual && assets.residual && assets.residual->model) {
        b.residual = std::move(assets.residual->model);
        b.residual_only = assets.residual->whole_image;
    }
    // Gains frozen at 1 (lr_gains 0: the HairInverse-like baseline) are not fitted numbers.
    nlohmann::json provenance = nlohmann::json::parse(assets.Field("provenance"), nullptr, false);
    const bool gains = !provenance.is_object() || provenance.value("gains_fitted", true);
    b.parameters = (b.residual_only ? 0 : Stage1ParameterCount(b.stage1, groom.capture, gains)) +
        (b.residual ? b.residual->coeffs().size() : 0);
    return b;
}

StatusOr<std::vector<capture::Image>> RenderBundleFrames(const FittedBundle& bundle, const scene::CaptureGroom& groom,
                                                         const std::vector<size_t>& frames,
                                                         const render::RenderSettings& settings,
                                                         render::RenderStats* stats) {
    const capture::Capture& cap = groom.capture;
    if (frames.empty()) return std::vector<capture::Image>{};
    render::RenderSettings with_head = settings;  // the head as the capture states it, or as fitted
    with_head.head_albedo = stage1::HeadAlbedoFor(cap, bundle.stage1);
    with_head.head_texture = groom.scene.head_texture.get();
    const size_t camera = cap.frames[frames[0]].camera;
    std::vector<capture::PointLight> lights;
    for (size_t i : frames) {
        const capture::Frame& f = cap.frames[i];
        if (f.camera != camera) return absl::InternalError("RenderBundleFrames: frames of different cameras");
        lights.push_back(bundle.stage1.GainedLight(cap.lights[f.light], f.light));
    }
    const capture::Camera& cam = cap.cameras[camera];
    std::vector<capture::Image> images;
    if (bundle.residual_only) {
        images.assign(frames.size(), capture::Image(cam.width, cam.height, 4));
    } else {
        GROOMLIGHT_ASSIGN_OR_RETURN(
            images, render::RenderOlat(*groom.scene.scene, bundle.material, cam, lights, with_head, stats));
    }
    for (size_t k = 0; k < frames.size(); ++k) {
        if (bundle.residual) {
            stage2::ResidualLighting rl;
            rl.point_lights = {lights[k]};
            GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image res,
                                        stage2::RenderResidual(*bundle.residual, groom.scene.strands, cap.hair.radius,
                                                               cam, rl, groom.scene.scene.get()));
            stage2::AddResidual(images[k], res);
        }
        const float exposure = float(cap.frames[frames[k]].exposure);
        for (float& v : images[k].pixels) v *= exposure;
    }
    return images;
}

}  // namespace groomlight::evaluation
