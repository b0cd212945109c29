// A capture folder from what a lab holds: cameras in nerfstudio or COLMAP form, a light table, OLAT
// images named by a pattern, the strands and the head (camera_formats.h converts the cameras and
// lights). The result is a groomlight.capture/1 folder whose files are hard links to the lab's
// (copies across file systems, or when asked), ready for `capture check`.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/capture/manifest.h"

namespace groomlight::capture {

struct ImportOptions {
    std::filesystem::path cameras;  ///< transforms.json or a COLMAP model folder
    std::filesystem::path lights;  ///< light table (.json or .csv)
    /// Path of the image of one camera under one light: "{camera}" and "{light}" are replaced by
    /// their ids, e.g. "olat/{camera}/{light}.exr". Pairs with no such file are not frames.
    std::string frames;
    std::string masks;  ///< per camera, "{camera}" replaced ("" = no masks)
    std::filesystem::path strands, head;  ///< head "" = none
    double scale_to_meters = 1;  ///< of the strands and the head
    double radius = kDefaultHairRadius;
    std::string curve_basis = "catmull_rom";
    std::optional<Vec3d> head_albedo;
    Vec3d default_intensity{1, 1, 1};  ///< for lights the table gives none
    std::vector<std::string> test_cameras, test_lights;
    bool copy = false;  ///< copy every file rather than hard-link it
    /// A frame whose camera and light make more than this angle at the hair's centre (the mean
    /// of the strands' points) is marked back-lit, as synthetic captures mark theirs; the fits
    /// skip such frames. 180 marks none. pbrt_lite's author calls its frame cam01_L015, at
    /// about 149 degrees, back-lit (its hair is seen through transmission): 140 leaves a margin.
    double back_lit_degrees = 140;
};

struct ImportReport {
    size_t cameras = 0, lights = 0, frames = 0, missing = 0;  ///< missing: (camera, light) pairs without a file
    size_t back_lit = 0;  ///< frames marked back-lit
};

/// Writes the capture into `out` (absent or empty); errors name the option and the file.
StatusOr<ImportReport> ImportCapture(const ImportOptions& options, const std::filesystem::path& out);

}  // namespace groomlight::capture
