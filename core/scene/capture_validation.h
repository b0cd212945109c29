// One capture validator with levels, used by `capture check`, `fit`, the client before upload
// and the daemon on CreateCapture, so that a capture one of them accepts the others accept too.
#pragma once

#include <filesystem>

#include "core/base/status.h"
#include "core/capture/manifest.h"
#include "core/geometry/strands.h"
#include "core/scene/capture_scene.h"

namespace groomlight::scene {

enum class CheckLevel {
    kManifest,  ///< the manifest parses, every field is valid, every referenced file exists
    kFiles,  ///< and every image and mask decodes at its camera's size, strands and head load
    kDeep,  ///< and the fit's prechecks: strands project onto the masks, images are not all
    ///< black, every training light lights hair
};

/// Validates the capture in `directory` up to `level`. Every problem found is appended to
/// `report` (when given); the status lists them all. A level runs only when the one below it
/// found nothing.
StatusOr<capture::Capture> ValidateCapture(const std::filesystem::path& directory, CheckLevel level,
                                           capture::ManifestReport* report = nullptr);

/// The deep level on data already read (strands in metres): the first problem, naming the
/// frame or light.
Status CheckFitInputs(const capture::Capture& capture, const geometry::StrandSet& strands, const FrameData& frames);

}  // namespace groomlight::scene
