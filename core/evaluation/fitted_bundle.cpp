#include "core/evaluation/fitted_bundle.h"

#include <nlohmann/json.hpp>

#include "core/apply/strand_edits.h"
#include "core/base/strings.h"
#include "core/stage1/appearance_assets.h"
#include "core/stage2/residual_render.h"
#include "core/stage2/stage2_fit.h"

namespace groomlight::evaluation {

StatusOr<render::HairMaterial> BundleMaterial(const std::filesystem::path& bundle, const stage1::Stage1Params& params,
                                              const scene::CaptureGroom& groom) {
    render::HairMaterial material = params.ToMaterial(groom.map.MapPoints(groom.scene.strands));
    GROOMLIGHT_ASSIGN_OR_RETURN(auto edits, apply::ReadStrandAbsorption(bundle));
    if (edits) GROOMLIGHT_RETURN_IF_ERROR(apply::ApplyStrandAbsorption(*edits, groom.scene.strands, material));
    return material;
}

size_t Stage1ParameterCount(const stage1::Stage1Params& p, const capture::Capture& capture, bool gains) {
    size_t n = stage1::Stage1Params::kGlobals + 3 * p.sigma_size().texels();
    if (p.rotation_size().texels() > 1) n += 3 * p.rotation_size().texels();  // a 1-texel volume is the frozen identity
    if (gains)
        for (size_t l = 0; l < capture.lights.size(); ++l) n += capture.IsTestLight(l) ? 0 : 3;
    return n;
}

StatusOr<FittedBundle> LoadFittedBundle(const std::filesystem::path& bundle, const scene::CaptureGroom& groom,
                                        bool with_residual) {
    GROOMLIGHT_ASSIGN_OR_RETURN(stage1::Stage1Assets assets, stage1::ReadStage1Assets(bundle));
    FittedBundle b;
    b.stage1 = std::move(assets.params);
    if (b.stage1.num_lights() != groom.capture.lights.size())
        return absl::InvalidArgumentError(StrCat("bundle '", bundle.string(), "': fitted for ", b.stage1.num_lights(),
                                                 " lights, the capture has ", groom.capture.lights.size()));
    GROOMLIGHT_ASSIGN_OR_RETURN(b.material, BundleMaterial(bundle, b.stage1, groom));
    if (with_residual) {
        auto r = stage2::ReadStage2Assets(bundle);
        if (r.ok()) {
            b.residual = std::move(r->model);
            b.residual_only = r->whole_image;
        } else if (!absl::IsNotFound(r.status())) {
            return r.status();
        }
    }
    // Gains frozen at 1 (lr_gains 0: the HairInverse-like baseline) are not fitted numbers.
    nlohmann::json doc = nlohmann::json::parse(assets.json, nullptr, false);
    const bool gains = !doc.is_object() || !doc.contains("provenance") || doc["provenance"].value("gains_fitted", true);
    b.parameters = (b.residual_only ? 0 : Stage1ParameterCount(b.stage1, groom.capture, gains)) + (b.residual ? b.residual->coeffs().size() : 0);
    return b;
}

StatusOr<std::vector<capture::Image>> RenderBundleFrames(const FittedBundle& bundle, const scene::CaptureGroom& groom,
                                                         const std::vector<size_t>& frames,
                                                         const render::RenderSettings& settings, render::RenderStats* stats) {
    const capture::Capture& cap = groom.capture;
    if (frames.empty()) return std::vector<capture::Image>{};
    const size_t camera = cap.frames[frames[0]].camera;
    std::vector<capture::PointLight> lights;
    for (size_t i : frames) {
        const capture::Frame& f = cap.frames[i];
        if (f.camera != camera) return absl::InternalError("RenderBundleFrames: frames of different cameras");
        capture::PointLight l = cap.lights[f.light];
        for (int k = 0; k < 3; ++k) l.intensity[size_t(k)] *= bundle.stage1.Gain(f.light, k);
        lights.push_back(l);
    }
    const capture::Camera& cam = cap.cameras[camera];
    std::vector<capture::Image> images;
    if (bundle.residual_only) {
        images.assign(frames.size(), capture::Image(cam.width, cam.height, 4));
    } else {
        GROOMLIGHT_ASSIGN_OR_RETURN(images, render::RenderOlat(*groom.scene.scene, bundle.material, cam, lights, settings, stats));
    }
    for (size_t k = 0; k < frames.size(); ++k) {
        if (bundle.residual) {
            stage2::ResidualLighting rl;
            rl.point_lights = {lights[k]};
            GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image res, stage2::RenderResidual(*bundle.residual, groom.scene.strands, cap.hair.radius,
                                                                                   cam, rl, groom.scene.scene.get()));
            stage2::AddResidual(images[k], res);
        }
        const float exposure = float(cap.frames[frames[k]].exposure);
        for (float& v : images[k].pixels) v *= exposure;
    }
    return images;
}

}  // namespace groomlight::evaluation
