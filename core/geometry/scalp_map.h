// Scalp parameterisation: a 2-D coordinate (u, v) in [0,1]^2 for every strand root such that
// nearby roots get nearby coordinates, plus w = normalised arc length along the strand. Stage 1's
// absorption and rotation volumes are indexed by (u, v, w).
//
// Two methods:
//  * kMeshUv: the head mesh's texture coordinates at the closest point to each root, used when
//    the roots lie on a UV-mapped mesh (median root-to-mesh distance under a bound) and that UV
//    chart is continuous over the roots (no seam between neighbouring roots).
//  * kEqualArea: Lambert azimuthal equal-area projection of root directions about a fitted head
//    centre, pole = the mean root direction. Continuous everywhere except the antipode of the
//    pole, which no scalp reaches.
// The map keeps its parameters so that any other groom on the same head maps consistently.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/strands.h"

namespace groomlight::geometry {

enum class ScalpMethod { kMeshUv, kEqualArea };
const char* ScalpMethodName(ScalpMethod m);

struct ScalpMapOptions {
    /// Roots count as lying on the mesh when their median distance to it is below this (metres).
    float max_median_root_distance = 0.02f;
    /// Forces a method; otherwise chosen as described above.
    std::optional<ScalpMethod> method;
};

class ScalpMap {
public:
    /// Builds the map from strands and an optional head mesh, both in metres.
    static StatusOr<ScalpMap> Build(const StrandSet& strands, const HeadMesh* head,
                                    const ScalpMapOptions& options = {});

    ScalpMethod method() const { return method_; }
    /// Why this method was chosen, for logs and reports.
    const std::string& reason() const { return reason_; }

    /// (u, v) of strand i's root of the strands the map was built from.
    const std::vector<Vec2f>& root_coordinates() const { return root_uv_; }

    /// Maps an arbitrary root position (metres) with the same parameters (clamped to [0,1]^2).
    Vec2f MapRoot(const Vec3f& root) const;

    /// Maps many root positions at once (one closest-point pass for the mesh-UV method).
    std::vector<Vec2f> MapRoots(const std::vector<Vec3f>& roots) const;

    /// (u, v, w) of every point of `strands` (w = normalised arc length), roots mapped anew.
    std::vector<Vec3f> MapPoints(const StrandSet& strands) const;

private:
    Vec2f EqualArea(const Vec3f& root) const;
    Vec2f NormalizeUv(Vec2f uv) const;

    ScalpMethod method_ = ScalpMethod::kEqualArea;
    std::string reason_;
    std::vector<Vec2f> root_uv_;
    // Equal-area parameters.
    Vec3f centre_, pole_, axis_u_, axis_v_;
    float rho_max_ = 2.f;
    // Mesh-UV parameters.
    HeadMesh mesh_copy_;
    Vec2f uv_min_, uv_scale_;
};

}  // namespace groomlight::geometry
