// A capture loaded for fitting and rendering: the manifest, its reference strands and head in
// metres with their Embree scene, the scalp map the volumes are indexed by, and every frame's
// image and mask. Both stages, evaluation, the applications and the daemon load it here.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include "core/base/status.h"
#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/scalp_map.h"
#include "core/geometry/strands.h"
#include "core/render/hair_scene.h"
#include "core/render/head_texture.h"

namespace groomlight::scene {

/// The head's linear albedo: the manifest's, or render::DefaultHeadAlbedo() when it states none.
Vec3f HeadAlbedo(const capture::Capture& capture);

/// The capture's reference strands, converted to metres (the manifest's scale_to_meters).
StatusOr<geometry::StrandSet> LoadStrandsInMeters(const capture::Capture& capture);

/// The head's albedo texture (null when the manifest names none), checked against `head`, the
/// capture's mesh; errors name /head/albedo_texture and the file.
StatusOr<std::shared_ptr<const render::HeadTexture>> LoadHeadTexture(const capture::Capture& capture,
                                                                     const geometry::HeadMesh& head);

/// The capture's reference strands (metres), head and their Embree scene.
struct CaptureScene {
    geometry::StrandSet strands;
    std::optional<geometry::HeadMesh> head;
    std::unique_ptr<render::HairScene> scene;
    /// The head's albedo over its UVs, when the manifest gives head.albedo_texture.
    std::shared_ptr<const render::HeadTexture> head_texture;

    const geometry::HeadMesh* head_or_null() const { return head ? &*head : nullptr; }
};
StatusOr<CaptureScene> LoadCaptureScene(const capture::Capture& capture);

/// HeadAlbedo, or the texture's mean when the scene has one (what records and reports show).
Vec3f HeadAlbedo(const capture::Capture& capture, const CaptureScene& scene);

/// A capture's groom as the fit saw it: the capture, its strands and head in metres, and the
/// scalp map the volumes are indexed by.
struct CaptureGroom {
    capture::Capture capture;
    CaptureScene scene;
    geometry::ScalpMap map;
};
StatusOr<CaptureGroom> LoadCaptureGroom(const std::filesystem::path& capture_dir);

/// Every frame's image and mask, read once for the checks and the fits (stage 1 and 2).
struct FrameData {
    std::vector<capture::Image> images, masks;
};
/// Errors name the frame (/frames/N/mask) when a mask is missing or a file does not decode.
StatusOr<FrameData> ReadFrames(const capture::Capture& capture);

}  // namespace groomlight::scene
