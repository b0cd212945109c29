// Light-stage layouts: light positions of a real stage (shared/data/lightstage/*.json:
// {"count": N, "positions": [[x, y, z], ...]} on a dome of radius about 1), used to place the
// point lights of synthetic captures.
#pragma once

#include <filesystem>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"

namespace groomlight::capture {

/// Reads and validates the positions; errors name the file and the JSON pointer.
StatusOr<std::vector<Vec3d>> ReadLightStagePositions(const std::filesystem::path& path);

}  // namespace groomlight::capture
