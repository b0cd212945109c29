// The settings of the one camera-path walk (path_sampler.h), apart so that light headers can
// hold them.
#pragma once

#include "core/base/vec.h"

namespace groomlight::render {

class HeadTexture;

/// The head's albedo where nothing states it (a capture's manifest may: scene::HeadAlbedo).
inline Vec3f DefaultHeadAlbedo() { return {0.35f, 0.25f, 0.2f}; }

struct WalkSettings {
    int max_bounces = 8;  ///< scattering events; 1 = direct lighting only
    int rr_depth = 5;  ///< Russian roulette from this bounce on (>= max_bounces: never)
    float shadow_epsilon = 1e-5f;  ///< metres: rays leave the head this far along its normal
    Vec3f head_albedo = DefaultHeadAlbedo();
    const HeadTexture* head_texture = nullptr;  ///< set: the head's albedo varies over it (head_albedo unused)
};

}  // namespace groomlight::render
