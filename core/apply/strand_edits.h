// Region edits given as a strand selection (ids, or the strands rooted in a world-space box).
// The fitted absorption lives in the scalp volume, which cannot single out strands, so a
// selection's new absorption is kept per strand in the bundle (strand_absorption.json) and
// laid over the volume's wherever the bundle is rendered or exported.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/bundle/asset_bundle.h"
#include "core/geometry/strands.h"
#include "core/render/path_tracer.h"

namespace groomlight::apply {

using bundle::StrandAbsorption;

/// Sets the points of every edited strand. INVALID_ARGUMENT when `strands` is not the groom the
/// ids belong to (another strand count).
Status ApplyStrandAbsorption(const StrandAbsorption& edits, const geometry::StrandSet& strands,
                             render::HairMaterial& material);

/// "3,7,10-20" (ids below `count`, ranges inclusive), sorted, without repeats.
StatusOr<std::vector<uint32_t>> ParseStrandIds(const std::string& text, size_t count);
/// The strands whose root lies in the box [lo, hi] (metres).
std::vector<uint32_t> StrandsRootedIn(const geometry::StrandSet& strands, const Vec3d& lo, const Vec3d& hi);

}  // namespace groomlight::apply
