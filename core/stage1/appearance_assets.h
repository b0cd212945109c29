// The stage-1 part of the appearance asset bundle (DESIGN.md 3.2): appearance.json
// ("groomlight.appearance/1": global BSDF parameters, volume sizes, refined light gains,
// provenance and fit metrics) plus OpenEXR volumes: sigma_a.exr (absorption per unit radius) and
// rotation.exr (Rodrigues vectors, radians), each layers x height rows of width texels, layer 0
// (roots) at the top, RGB = the three components. Readable without the server; unknown fields
// of appearance.json are kept when a bundle is rewritten.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/stage1/stage1_params.h"

namespace groomlight::stage1 {

inline constexpr const char* kAppearanceFormat = "groomlight.appearance/1";

struct Stage1Assets {
    Stage1Params params;
    std::vector<std::string> light_ids;  ///< the gains' lights, in order
    std::string json;                    ///< the whole appearance.json (kept for unknown fields)
};

/// `extra` (a JSON object: provenance, metrics) is merged into appearance.json.
Status WriteStage1Assets(const std::filesystem::path& dir, const Stage1Params& params,
                         const std::vector<std::string>& light_ids, const std::string& extra_json);
StatusOr<Stage1Assets> ReadStage1Assets(const std::filesystem::path& dir);

}  // namespace groomlight::stage1
