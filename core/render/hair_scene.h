// Embree 3 scene of hair strands (round curves with per-point radius) and an optional head mesh
// (triangles, a diffuse occluder). Gives hits with the fibre shading frame and the geometric h
// of hair_bsdf.md section 7.2, and rays that skip the strand they leave.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/strands.h"

struct RTCRayHit;

namespace groomlight::render {

/// How the round curves pass through a strand's points: straight segments, a uniform cubic
/// B-spline (smooth, near the points) or a uniform Catmull-Rom spline (smooth, through them, as
/// pbrt scenes converted from polylines are).
enum class CurveBasis { kLinear, kBSpline, kCatmullRom };
const char* CurveBasisName(CurveBasis b);
/// The basis named "linear", "bspline" or "catmull_rom"; INVALID_ARGUMENT otherwise.
StatusOr<CurveBasis> CurveBasisFromName(const std::string& name);

struct SceneOptions {
    CurveBasis basis = CurveBasis::kCatmullRom;
    float default_radius = 4.0e-5f;  ///< metres, used when the strands carry no radius
};

inline constexpr uint32_t kNoStrand = 0xffffffffu;

struct SurfaceHit {
    enum class Kind { kNone, kHair, kHead } kind = Kind::kNone;
    float t = 0;
    Vec3f position;
    // Hair: strand, segment (first point index of the segment in the strand set) and u in it.
    uint32_t strand = kNoStrand;
    uint32_t point = 0;
    float u = 0;
    Vec3f tangent;  ///< unit fibre direction, root to tip
    Vec3f normal;  ///< unit: hair = geometric normal made orthogonal to the tangent; head = faces the ray
    float h = 0;  ///< signed offset across the fibre, in [-1, 1]
    // Head: `point` is the triangle and (u, v) the barycentrics of its second and third vertices.
    float v = 0;
};

class HairScene {
public:
    /// Builds the scene from strands and an optional head, both already in metres.
    static StatusOr<std::unique_ptr<HairScene>> Create(const geometry::StrandSet& strands,
                                                       const geometry::HeadMesh* head,
                                                       const SceneOptions& options = {});
    ~HairScene();
    HairScene(const HairScene&) = delete;
    HairScene& operator=(const HairScene&) = delete;

    /// Closest hit along org + t dir for t in (tnear, tfar); hits on `skip_strand` are ignored.
    SurfaceHit Intersect(const Vec3f& org, const Vec3f& dir, float tnear, float tfar,
                         uint32_t skip_strand = kNoStrand) const;
    /// Bare Embree closest-hit query (no shading, no filter context): distance or +inf.
    /// Benchmarks use it as the raw intersection baseline.
    float IntersectDistance(const Vec3f& org, const Vec3f& dir) const;
    /// True when anything blocks the segment (hair fibres are opaque to shadow rays).
    bool Occluded(const Vec3f& org, const Vec3f& dir, float tnear, float tfar, uint32_t skip_strand = kNoStrand) const;

    const geometry::StrandSet& strands() const { return strands_; }
    CurveBasis basis() const { return options_.basis; }
    size_t num_segments() const { return segment_strand_.size(); }
    Vec3f bounds_min() const { return bounds_min_; }
    Vec3f bounds_max() const { return bounds_max_; }
    bool has_head() const { return head_geometry_ != kInvalid; }

private:
    HairScene() = default;
    // The one closest-hit query behind Intersect and IntersectDistance.
    RTCRayHit ClosestHit(const Vec3f& org, const Vec3f& dir, float tnear, float tfar, uint32_t skip_strand) const;
    // The strands as round curves (with the map from segment to strand and point), the head as
    // triangles; both grow the bounds.
    Status AttachHair();
    Status AttachHead(const geometry::HeadMesh& head);
    static constexpr unsigned kInvalid = 0xffffffffu;

    struct Impl;
    std::unique_ptr<Impl> impl_;
    geometry::StrandSet strands_;
    SceneOptions options_;
    std::vector<uint32_t> segment_strand_;  ///< primID -> strand
    std::vector<uint32_t> segment_point_;  ///< primID -> first point of the segment
    unsigned hair_geometry_ = kInvalid, head_geometry_ = kInvalid;
    Vec3f bounds_min_, bounds_max_;
};

}  // namespace groomlight::render
