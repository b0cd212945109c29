#include "core/apply/groom_transfer.h"

#include "core/base/strings.h"
#include "core/splat/strand_gaussians.h"

namespace groomlight::apply {

std::vector<uint32_t> ResidualCarriers(const geometry::StrandSet& strands, double radius,
                                       const stage2::ResidualConfig& config) {
    return splat::BuildStrandGaussians(strands, radius, config.gaussian_options()).source_strand;
}

std::vector<Vec3f> StrandRoots(const geometry::StrandSet& strands, const std::vector<uint32_t>& ids) {
    std::vector<Vec3f> roots;
    roots.reserve(ids.size());
    for (uint32_t s : ids) roots.push_back(strands.points[strands.offsets[s]]);
    return roots;
}

bool SameTopology(const geometry::StrandSet& a, const geometry::StrandSet& b) { return a.offsets == b.offsets; }

StatusOr<GroomAppearance> TransferAppearance(const stage1::Stage1Params& stage1, const stage2::ResidualModel* residual,
                                             const geometry::StrandSet& capture_strands, const geometry::HeadMesh* head,
                                             const geometry::StrandSet& target, double radius) {
    if (target.num_strands() == 0) return absl::InvalidArgumentError("the target groom has no strands");
    GROOMLIGHT_ASSIGN_OR_RETURN(geometry::ScalpMap map, geometry::ScalpMap::Build(capture_strands, head));
    GroomAppearance out;
    out.same_topology = SameTopology(capture_strands, target);
    if (out.same_topology) {
        out.material = stage1.ToMaterial(map.MapPoints(capture_strands));  // rest (u, v, w), point for point
        if (residual) out.residual = *residual;
        return out;
    }
    out.material = stage1.ToMaterial(map.MapPoints(target));
    if (!residual) return out;
    const stage2::ResidualConfig& c = residual->config();
    std::vector<uint32_t> from = ResidualCarriers(capture_strands, radius, c), to = ResidualCarriers(target, radius, c);
    if (from.size() != residual->num_strands())
        return absl::InvalidArgumentError(StrCat("residual: ", residual->num_strands(),
                                                 " carrying strands, but the capture's groom gives ", from.size(),
                                                 ": the residual belongs to another groom"));
    std::vector<Vec2f> from_uv = map.MapRoots(StrandRoots(capture_strands, from)),
                       to_uv = map.MapRoots(StrandRoots(target, to));
    stage2::ResidualModel model(c, to.size());
    const size_t block = c.per_strand();
    for (size_t j = 0; j < to_uv.size(); ++j) {
        size_t best = 0;
        float best_d = 1e30f;
        for (size_t i = 0; i < from_uv.size(); ++i) {
            float dx = from_uv[i].x - to_uv[j].x, dy = from_uv[i].y - to_uv[j].y, d2 = dx * dx + dy * dy;
            if (d2 < best_d) {
                best_d = d2;
                best = i;
            }
        }
        out.max_root_distance_uv = std::max(out.max_root_distance_uv, double(std::sqrt(best_d)));
        std::copy_n(residual->coeffs().begin() + std::ptrdiff_t(best * block), block,
                    model.coeffs().begin() + std::ptrdiff_t(j * block));
    }
    out.residual = std::move(model);
    return out;
}

}  // namespace groomlight::apply
