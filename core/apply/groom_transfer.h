// The fitted appearance on strands other than the capture's (the paper's section 4.4):
//  * animation frames of the captured groom (same strand count and points per strand): every
//    point keeps the (u, v, w) of its rest position, so the appearance moves with the hair, and
//    the residual applies strand for strand;
//  * any other groom rooted on the same head: roots mapped with the capture's scalp map (its
//    parameters, not a map fitted to the new groom), w by arc length; each new carrying strand of
//    the residual takes the coefficients of the capture's carrying strand nearest its root in
//    (u, v).
#pragma once

#include <optional>

#include "core/base/status.h"
#include "core/capture/manifest.h"
#include "core/stage1/stage1_params.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/scalp_map.h"
#include "core/geometry/strands.h"
#include "core/render/path_tracer.h"
#include "core/stage2/residual_model.h"

namespace groomlight::apply {

/// The strands of `strands` that carry a residual of `config` (their index in the groom), in
/// the residual's order.
std::vector<uint32_t> ResidualCarriers(const geometry::StrandSet& strands, double radius,
                                       const stage2::ResidualConfig& config);
/// The root of each strand in `ids`.
std::vector<Vec3f> StrandRoots(const geometry::StrandSet& strands, const std::vector<uint32_t>& ids);

/// True when `b` has a's strand count and a's points per strand.
bool SameTopology(const geometry::StrandSet& a, const geometry::StrandSet& b);

struct GroomAppearance {
    render::HairMaterial material;  ///< per-point absorption and rotation for the target
    std::optional<stage2::ResidualModel> residual;
    bool same_topology = false;
    double max_root_distance_uv = 0;  ///< other grooms: farthest residual root match, in (u, v)
};

/// `capture_strands` and `target` in metres; `residual` may be null (stage 1 only).
StatusOr<GroomAppearance> TransferAppearance(const stage1::Stage1Params& stage1, const stage2::ResidualModel* residual,
                                             const geometry::StrandSet& capture_strands, const geometry::HeadMesh* head,
                                             const geometry::StrandSet& target, double radius);

}  // namespace groomlight::apply
