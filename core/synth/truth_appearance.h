// The truth appearance of a synthetic capture: Chiang parameters plus what real hair has and a
// plain BSDF lacks (GroomLight, section 3): a root-to-tip colour gradient, per-wisp colour
// variation, a fraction of differently coloured strands, per-strand roughness variation, and two
// lobes that lie outside the fitted model altogether: a narrow per-strand sheen and a broad
// scattering lobe on every strand.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "core/base/status.h"
#include "core/geometry/strands.h"
#include "core/render/path_tracer.h"
#include "core/synth/synth_config.h"
#include "core/synth/truth_effects.h"

namespace groomlight::synth {

struct TruthAppearance {
    render::HairMaterial material;  ///< global parameters + per-point sigma_a
    TruthEffects effects;  ///< per-strand roughness and the two extra lobes
    std::vector<uint32_t> strand_wisp;  ///< wisp index of each strand
    std::vector<uint8_t> strand_odd;  ///< 1 for a differently coloured strand

    /// The material with the effects attached, for rendering the truth (valid while this lives).
    render::HairMaterial RenderMaterial() const;
};

/// The material's global fields from the config (Chiang parameters, the mean sigma_a, the
/// sheen's width, the broad lobe); the per-strand and per-point arrays are not touched.
void SetTruthGlobals(const AppearanceConfig& config, TruthAppearance& truth);

/// Deterministic in `seed`. Strands in metres.
TruthAppearance BuildTruthAppearance(const geometry::StrandSet& strands, const AppearanceConfig& config, uint64_t seed);

/// Binary round trip of the per-point and per-strand arrays (truth/appearance.bin) and of the
/// global parameters (kept in truth/truth.json by the caller).
Status WriteTruthAppearance(const std::filesystem::path& path, const TruthAppearance& truth);
StatusOr<TruthAppearance> ReadTruthAppearance(const std::filesystem::path& path);

}  // namespace groomlight::synth
