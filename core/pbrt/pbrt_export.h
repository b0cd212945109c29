// Export of the stage-1 appearance to a pbrt-v4 scene (https://pbrt.org/fileformat-v4): every
// strand as one cubic Bezier "curve" of type cylinder (its linear, B-spline or Catmull-Rom curve
// converted exactly), the
// fitted Chiang parameters as "hair" materials, and the capture's camera and point lights.
// pbrt's hair material has one absorption per material, so the per-strand absorption of the
// volume is kept by grouping strands into at most N materials (k-means in log sigma_a); the
// report says how far any strand's absorption lies from its group's. Rotation correctives and
// the stage-2 residual have no pbrt counterpart and are not exported.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/camera.h"
#include "core/capture/manifest.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/strands.h"
#include "core/render/path_tracer.h"
#include "core/render/walk_settings.h"

namespace groomlight::pbrt {

/// Strands grouped by absorption: each group's sigma_a (geometric mean of its strands') and
/// every strand's group.
struct AbsorptionGroups {
    std::vector<Vec3d> sigma_a;
    std::vector<uint32_t> group_of_strand;
};
/// Deterministic k-means (Lloyd, in log sigma_a) with at most `max_groups` groups, started from
/// quantiles of the strands sorted by mean log absorption.
AbsorptionGroups GroupAbsorption(const std::vector<Vec3d>& strand_sigma_a, int max_groups);

/// Per strand: the geometric mean over its points of the material's absorption.
std::vector<Vec3d> StrandAbsorption(const geometry::StrandSet& strands, const render::HairMaterial& material);

struct PbrtSceneInput {
    const geometry::StrandSet* strands = nullptr;  ///< metres
    double radius = 4e-5;  ///< fibre radius, metres
    render::CurveBasis basis = render::CurveBasis::kCatmullRom;  ///< the curves through the points
    const render::HairMaterial* material = nullptr;
    const geometry::HeadMesh* head = nullptr;  ///< optional, a diffuse occluder
    Vec3f head_albedo = render::DefaultHeadAlbedo();
    /// The head's albedo image (linear) instead, over the mesh's UVs: an absolute path.
    std::string head_albedo_texture;
    std::optional<capture::Camera> camera;  ///< none: the file has no camera (pbrt's default)
    std::vector<capture::PointLight> lights;
    int spp = 64, max_depth = 8;
    std::string image = "groomlight.exr";  ///< pbrt's output file name
};

struct PbrtExportReport {
    size_t strands = 0, control_points = 0;
    int materials = 0;
    /// Largest relative difference, over strands and channels, between a strand's absorption
    /// and its material's.
    double max_sigma_a_error = 0;
};

StatusOr<PbrtExportReport> WritePbrtScene(const std::filesystem::path& file, const PbrtSceneInput& in,
                                          int max_materials);

}  // namespace groomlight::pbrt
