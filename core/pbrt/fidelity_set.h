// pbrt-v3 reference frames of a known scene (a `pbrt_lite.fidelity/1` folder): the strands,
// material, cameras and lights pbrt rendered, each frame's pbrt images and mask, and pbrt's own
// noise ceiling (the PSNR of two disjoint pbrt renders). Rendering the same frames with the
// true scene and scoring them here tells whether our forward model is pbrt's, independently of
// our own synthetic captures.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/capture/camera.h"
#include "core/capture/manifest.h"
#include "core/geometry/strands.h"
#include "core/render/hair_scene.h"
#include "core/render/path_tracer.h"

namespace groomlight::pbrt {

struct FidelityFrame {
    std::string id;
    size_t camera = 0, light = 0;  ///< indices into FidelitySet::cameras / lights
    std::filesystem::path image;  ///< pbrt at 1024 spp
    std::filesystem::path second_image;  ///< a second, disjoint 1024-spp pbrt estimate
    std::filesystem::path clean_image;  ///< pbrt at 2048 spp
    std::filesystem::path mask;
    double ceiling_db = 0;  ///< PSNR of the two 1024-spp pbrt renders (linear, peak 1, in the mask)
    double pbrt_seconds = 0;  ///< pbrt's single-thread time at 1024 spp (0: not recorded)
};

struct FidelitySet {
    std::filesystem::path directory;
    geometry::StrandSet strands;  ///< metres
    double radius = 4e-5;  ///< fibre radius, metres
    render::HairMaterial material;  ///< the true material
    int max_depth = 8;  ///< pbrt's maxdepth: light is gathered at up to this many path vertices
    std::vector<capture::Camera> cameras;
    std::vector<capture::PointLight> lights;
    std::vector<FidelityFrame> frames;
};

/// Reads `dir`/fidelity.json and the strands it names; errors name the file and the field.
StatusOr<FidelitySet> LoadFidelitySet(const std::filesystem::path& dir);

/// Our render of one frame against pbrt's. Scores are linear PSNR, peak 1, inside the mask.
struct FidelityScore {
    double psnr_db = 0;  ///< against pbrt's 1024-spp frame: comparable to ceiling_db
    double ceiling_db = 0;
    double clean_psnr_db = 0;  ///< against pbrt's 2048-spp frame
    double brightness_ratio = 0;  ///< our mean in the mask over pbrt's 2048-spp mean
    double seconds = 0;  ///< our render time
    uint64_t nonfinite_samples = 0;
};

/// The scene of the set with `basis` (what the curves through the points are).
StatusOr<std::unique_ptr<render::HairScene>> BuildFidelityScene(const FidelitySet& set, render::CurveBasis basis);

/// Renders `frame` with the true material and the set's depth (settings.max_bounces is replaced
/// by max_depth; spp, seed and roulette are the caller's) and scores it against pbrt's images.
StatusOr<FidelityScore> ScoreFidelityFrame(const FidelitySet& set, const render::HairScene& scene,
                                           const FidelityFrame& frame, render::RenderSettings settings);

}  // namespace groomlight::pbrt
