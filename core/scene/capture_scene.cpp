#include "core/scene/capture_scene.h"

#include "core/base/strings.h"
#include "core/geometry/strand_io.h"
#include "core/render/walk_settings.h"

namespace groomlight::scene {

Vec3f HeadAlbedo(const capture::Capture& capture) {
    return capture.head && capture.head->albedo ? Vec3f(*capture.head->albedo) : render::DefaultHeadAlbedo();
}

StatusOr<geometry::StrandSet> LoadStrandsInMeters(const capture::Capture& capture) {
    return geometry::ReadStrandsInMeters(capture.Resolve(capture.hair.strands), capture.hair.scale_to_meters);
}

StatusOr<std::shared_ptr<const render::HeadTexture>> LoadHeadTexture(const capture::Capture& capture,
                                                                     const geometry::HeadMesh& head) {
    if (!capture.head || capture.head->albedo_texture.empty()) return std::shared_ptr<const render::HeadTexture>();
    const std::string field = StrCat("/head/albedo_texture '", capture.head->albedo_texture, "'");
    auto image = capture::ReadImage(capture.Resolve(capture.head->albedo_texture));
    if (!image.ok()) return absl::InvalidArgumentError(StrCat(field, ": ", image.status().message()));
    return render::HeadTexture::Create(*image, head, field);
}

StatusOr<CaptureScene> LoadCaptureScene(const capture::Capture& capture) {
    CaptureScene cs;
    GROOMLIGHT_ASSIGN_OR_RETURN(cs.strands, LoadStrandsInMeters(capture));
    if (capture.head) {
        GROOMLIGHT_ASSIGN_OR_RETURN(cs.head, geometry::ReadHeadMesh(capture.Resolve(capture.head->mesh)));
        cs.head->Scale(float(capture.head->scale_to_meters));
        GROOMLIGHT_ASSIGN_OR_RETURN(cs.head_texture, LoadHeadTexture(capture, *cs.head));
    }
    render::SceneOptions so;
    so.default_radius = float(capture.hair.radius);
    GROOMLIGHT_ASSIGN_OR_RETURN(so.basis, render::CurveBasisFromName(capture.hair.curve_basis));
    GROOMLIGHT_ASSIGN_OR_RETURN(cs.scene, render::HairScene::Create(cs.strands, cs.head_or_null(), so));
    return cs;
}

Vec3f HeadAlbedo(const capture::Capture& capture, const CaptureScene& scene) {
    return scene.head_texture ? scene.head_texture->mean() : HeadAlbedo(capture);
}

StatusOr<CaptureGroom> LoadCaptureGroom(const std::filesystem::path& capture_dir) {
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Capture cap, capture::LoadCapture(capture_dir));
    GROOMLIGHT_ASSIGN_OR_RETURN(CaptureScene scene, LoadCaptureScene(cap));
    GROOMLIGHT_ASSIGN_OR_RETURN(geometry::ScalpMap map, geometry::ScalpMap::Build(scene.strands, scene.head_or_null()));
    return CaptureGroom{std::move(cap), std::move(scene), std::move(map)};
}

StatusOr<FrameData> ReadFrames(const capture::Capture& capture) {
    FrameData d;
    for (size_t i = 0; i < capture.frames.size(); ++i) {
        const capture::Frame& f = capture.frames[i];
        if (f.mask.empty())
            return absl::InvalidArgumentError(StrCat("/frames/", i, "/mask: stage 1 needs a hair mask"));
        GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image im, capture::ReadFrameImage(capture, i));
        GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image m, capture::ReadFrameMask(capture, i));
        d.images.push_back(std::move(im));
        d.masks.push_back(std::move(m));
    }
    return d;
}

}  // namespace groomlight::scene
