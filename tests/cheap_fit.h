// The stage-1 cache of tests that check plumbing (the service, checkpoints, ranks, the ordering
// of variants) rather than recovery: 4 spp traced afresh every 50 iterations, about a fifth of
// the default's time on `tiny`. The defaults (16 every 10) are for recovering the material.
#pragma once

#include "core/stage1/stage1_fit.h"

namespace groomlight {

/// As FIT.json keys, to splice into a config object.
inline constexpr const char* kCheapCacheKeys = R"("cache_spp": 4, "refresh_every": 50)";

inline void UseCheapCache(stage1::Stage1Options& o) {
    o.cache_spp = 4;
    o.refresh_every = 50;
}

}  // namespace groomlight
