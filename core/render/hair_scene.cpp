#include "core/render/hair_scene.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <string>

#include <embree3/rtcore.h>

#include "core/base/log.h"
#include "core/base/strings.h"

namespace groomlight::render {

const char* CurveBasisName(CurveBasis b) {
    switch (b) {
        case CurveBasis::kLinear: return "linear";
        case CurveBasis::kBSpline: return "bspline";
        case CurveBasis::kCatmullRom: return "catmull_rom";
    }
    return "linear";
}

StatusOr<CurveBasis> CurveBasisFromName(const std::string& name) {
    for (CurveBasis b : {CurveBasis::kLinear, CurveBasis::kBSpline, CurveBasis::kCatmullRom})
        if (name == CurveBasisName(b)) return b;
    return absl::InvalidArgumentError(
        StrCat("curve basis \"", name, "\": expected one of linear, bspline, catmull_rom"));
}

namespace {

// Embree reports errors through a callback; keep the last one for the Status we return.
struct DeviceErrors {
    std::mutex mutex;
    std::string last;
};

void OnDeviceError(void* user, RTCError code, const char* message) {
    auto* errors = static_cast<DeviceErrors*>(user);
    std::lock_guard<std::mutex> lock(errors->mutex);
    errors->last = StrCat("Embree error ", int(code), ": ", message ? message : "");
}

// Ray context that carries the strand to skip into the filter callbacks.
struct SkipContext {
    RTCIntersectContext base;
    uint32_t skip_strand;
    const uint32_t* segment_strand;
};

SkipContext MakeSkipContext(uint32_t skip_strand, const uint32_t* segment_strand) {
    SkipContext ctx;
    rtcInitIntersectContext(&ctx.base);
    ctx.skip_strand = skip_strand;
    ctx.segment_strand = segment_strand;
    return ctx;
}

RTCRay MakeRay(const Vec3f& org, const Vec3f& dir, float tnear, float tfar) {
    RTCRay ray;
    ray.org_x = org.x;
    ray.org_y = org.y;
    ray.org_z = org.z;
    ray.dir_x = dir.x;
    ray.dir_y = dir.y;
    ray.dir_z = dir.z;
    ray.tnear = tnear;
    ray.tfar = tfar;
    ray.time = 0;
    ray.mask = 0xffffffffu;
    ray.id = 0;
    ray.flags = 0;
    return ray;
}

// A ray leaving a strand ignores the whole strand: the BSDF holds the path inside the fibre.
// (Skipping only the fibre it crosses, as pbrt's offset origins do, changed 12 of 6,400 pixels of
// pbrt_lite's back-lit frame and moved the clean-capture recovery of beta_n from -4.8 % to
// -5.6 %: not kept.)
void SkipOwnStrand(const RTCFilterFunctionNArguments* args) {
    const auto* ctx = reinterpret_cast<const SkipContext*>(args->context);
    if (ctx->skip_strand == kNoStrand) return;
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] == 0) continue;
        unsigned prim = RTCHitN_primID(args->hit, args->N, i);
        if (ctx->segment_strand[prim] == ctx->skip_strand) args->valid[i] = 0;
    }
}

}  // namespace

struct HairScene::Impl {
    DeviceErrors errors;
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
    ~Impl() {
        if (scene) rtcReleaseScene(scene);
        if (device) rtcReleaseDevice(device);
    }
};

HairScene::~HairScene() = default;

Status HairScene::AttachHair() {
    const geometry::StrandSet& strands = strands_;
    Impl& impl = *impl_;
    // Cubic bases get phantom end points (2 p0 - p1 and 2 pn - pn-1): the B-spline then starts
    // and ends at the strand's end points, and Catmull-Rom has the tangents pbrt's conversion uses.
    const bool cubic = options_.basis != CurveBasis::kLinear;
    const size_t num_segments = strands.num_points() - strands.num_strands();
    const size_t num_vertices = cubic ? strands.num_points() + 2 * strands.num_strands() : strands.num_points();
    const RTCGeometryType type = options_.basis == CurveBasis::kBSpline ? RTC_GEOMETRY_TYPE_ROUND_BSPLINE_CURVE
        : options_.basis == CurveBasis::kCatmullRom                     ? RTC_GEOMETRY_TYPE_ROUND_CATMULL_ROM_CURVE
                                                                        : RTC_GEOMETRY_TYPE_ROUND_LINEAR_CURVE;
    RTCGeometry geom = rtcNewGeometry(impl.device, type);
    auto* vertices = static_cast<float*>(
        rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), num_vertices));
    auto* indices = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT, sizeof(unsigned), num_segments));
    uint8_t* flags = nullptr;
    if (!cubic) {
        flags = static_cast<uint8_t*>(
            rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_FLAGS, 0, RTC_FORMAT_UCHAR, sizeof(uint8_t), num_segments));
    }
    if (!vertices || !indices) return absl::ResourceExhaustedError(StrCat("Embree: ", impl.errors.last));
    segment_strand_.resize(num_segments);
    segment_point_.resize(num_segments);
    auto radius_of = [&](size_t point) {
        return strands.radius.empty() ? options_.default_radius : strands.radius[point];
    };
    auto put = [&](size_t v, const Vec3f& p, float r) {
        vertices[4 * v] = p.x;
        vertices[4 * v + 1] = p.y;
        vertices[4 * v + 2] = p.z;
        vertices[4 * v + 3] = r;
    };
    size_t seg = 0, vtx = 0;
    for (size_t st = 0; st < strands.num_strands(); ++st) {
        uint32_t b = strands.offsets[st], n = strands.strand_size(st);
        size_t first_vertex = vtx;
        if (cubic) put(vtx++, strands.points[b] * 2.f - strands.points[b + 1], radius_of(b));
        for (uint32_t k = 0; k < n; ++k) {
            put(vtx++, strands.points[b + k], radius_of(b + k));
            bounds_min_ = Min(bounds_min_, strands.points[b + k]);
            bounds_max_ = Max(bounds_max_, strands.points[b + k]);
        }
        if (cubic) put(vtx++, strands.points[b + n - 1] * 2.f - strands.points[b + n - 2], radius_of(b + n - 1));
        for (uint32_t k = 0; k + 1 < n; ++k, ++seg) {
            indices[seg] = static_cast<unsigned>(first_vertex + k);
            if (flags)
                flags[seg] = uint8_t((k > 0 ? RTC_CURVE_FLAG_NEIGHBOR_LEFT : 0) |
                                     (k + 2 < n ? RTC_CURVE_FLAG_NEIGHBOR_RIGHT : 0));
            segment_strand_[seg] = static_cast<uint32_t>(st);
            segment_point_[seg] = b + k;
        }
    }
    rtcSetGeometryIntersectFilterFunction(geom, SkipOwnStrand);
    rtcSetGeometryOccludedFilterFunction(geom, SkipOwnStrand);
    rtcCommitGeometry(geom);
    hair_geometry_ = rtcAttachGeometry(impl.scene, geom);
    rtcReleaseGeometry(geom);
    return Status();
}

Status HairScene::AttachHead(const geometry::HeadMesh& head) {
    Impl& impl = *impl_;
    RTCGeometry tri = rtcNewGeometry(impl.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* tv = static_cast<float*>(rtcSetNewGeometryBuffer(tri, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), head.positions.size()));
    auto* ti = static_cast<unsigned*>(rtcSetNewGeometryBuffer(tri, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(unsigned), head.triangles.size()));
    if (!tv || !ti) return absl::ResourceExhaustedError(StrCat("Embree: ", impl.errors.last));
    for (size_t i = 0; i < head.positions.size(); ++i) {
        tv[3 * i] = head.positions[i].x;
        tv[3 * i + 1] = head.positions[i].y;
        tv[3 * i + 2] = head.positions[i].z;
        bounds_min_ = Min(bounds_min_, head.positions[i]);
        bounds_max_ = Max(bounds_max_, head.positions[i]);
    }
    for (size_t i = 0; i < head.triangles.size(); ++i)
        for (int k = 0; k < 3; ++k) ti[3 * i + size_t(k)] = head.triangles[i][size_t(k)];
    rtcCommitGeometry(tri);
    head_geometry_ = rtcAttachGeometry(impl.scene, tri);
    rtcReleaseGeometry(tri);
    return Status();
}

StatusOr<std::unique_ptr<HairScene>> HairScene::Create(const geometry::StrandSet& strands,
                                                       const geometry::HeadMesh* head, const SceneOptions& options) {
    GROOMLIGHT_RETURN_IF_ERROR(strands.Validate("scene strands"));
    std::unique_ptr<HairScene> s(new HairScene());
    s->impl_ = std::make_unique<Impl>();
    s->strands_ = strands;
    s->options_ = options;
    s->bounds_min_ = Vec3f(INFINITY, INFINITY, INFINITY);
    s->bounds_max_ = Vec3f(-INFINITY, -INFINITY, -INFINITY);
    Impl& impl = *s->impl_;
    impl.device = rtcNewDevice("verbose=0");
    if (!impl.device) return absl::InternalError("Embree: cannot create a device");
    rtcSetDeviceErrorFunction(impl.device, OnDeviceError, &impl.errors);
    impl.scene = rtcNewScene(impl.device);
    rtcSetSceneBuildQuality(impl.scene, RTC_BUILD_QUALITY_HIGH);
    // A head-only scene (no strands) is allowed: synthetic masks test head occlusion with it.
    const size_t num_segments = strands.num_points() - strands.num_strands();
    if (num_segments > 0) GROOMLIGHT_RETURN_IF_ERROR(s->AttachHair());
    if (head && !head->triangles.empty()) GROOMLIGHT_RETURN_IF_ERROR(s->AttachHead(*head));
    rtcCommitScene(impl.scene);
    if (rtcGetDeviceError(impl.device) != RTC_ERROR_NONE || !impl.errors.last.empty())
        return absl::InternalError(StrCat("Embree scene build failed: ", impl.errors.last));
    GetLogger("core.render")
        ->info("scene: {} strands, {} {} segments, head {}", strands.num_strands(), num_segments,
               CurveBasisName(options.basis), head ? "yes" : "no");
    return s;
}

RTCRayHit HairScene::ClosestHit(const Vec3f& org, const Vec3f& dir, float tnear, float tfar,
                                uint32_t skip_strand) const {
    SkipContext ctx = MakeSkipContext(skip_strand, segment_strand_.data());
    RTCRayHit rh;
    rh.ray = MakeRay(org, dir, tnear, tfar);
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(impl_->scene, &ctx.base, &rh);
    return rh;
}

SurfaceHit HairScene::Intersect(const Vec3f& org, const Vec3f& dir, float tnear, float tfar,
                                uint32_t skip_strand) const {
    RTCRayHit rh = ClosestHit(org, dir, tnear, tfar, skip_strand);
    SurfaceHit hit;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return hit;
    hit.t = rh.ray.tfar;
    hit.position = org + dir * hit.t;
    Vec3f d = Normalize(dir);
    Vec3f ng = Normalize(Vec3f(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z));
    if (rh.hit.geomID == head_geometry_) {
        hit.kind = SurfaceHit::Kind::kHead;
        hit.normal = Dot(ng, d) > 0 ? -ng : ng;
        hit.point = rh.hit.primID;
        hit.u = rh.hit.u;
        hit.v = rh.hit.v;
        return hit;
    }
    hit.kind = SurfaceHit::Kind::kHair;
    hit.strand = segment_strand_[rh.hit.primID];
    hit.point = segment_point_[rh.hit.primID];
    hit.u = rh.hit.u;
    float p[4], dp[4];
    RTCGeometry geom = rtcGetGeometry(impl_->scene, hair_geometry_);
    rtcInterpolate1(geom, rh.hit.primID, rh.hit.u, rh.hit.v, RTC_BUFFER_TYPE_VERTEX, 0, p, dp, nullptr, 4);
    Vec3f tangent(dp[0], dp[1], dp[2]);
    float len = Length(tangent);
    if (!(len > 0)) {
        const auto& pts = strands_.points;
        tangent = pts[hit.point + 1] - pts[hit.point];
        len = Length(tangent);
    }
    hit.tangent = tangent / len;
    // Geometric normal orthogonal to the tangent; fall back to (P - C) when Ng degenerates.
    Vec3f n = ng - hit.tangent * Dot(ng, hit.tangent);
    if (LengthSquared(n) < 1e-12f) {
        Vec3f c(p[0], p[1], p[2]);
        n = (hit.position - c) - hit.tangent * Dot(hit.position - c, hit.tangent);
    }
    n = Normalize(n);
    if (Dot(n, d) > 0) n = -n;  // front side faces the ray
    hit.normal = n;
    // h = n . normalize(t x d)  (geometric sign, hair_bsdf.md 7.2 step 4)
    Vec3f side = Cross(hit.tangent, d);
    float side_len = Length(side);
    hit.h = side_len > 0 ? std::clamp(Dot(n, side / side_len), -1.f, 1.f) : 0.f;
    return hit;
}

float HairScene::IntersectDistance(const Vec3f& org, const Vec3f& dir) const {
    RTCRayHit rh = ClosestHit(org, dir, 0.f, INFINITY, kNoStrand);
    return rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? INFINITY : rh.ray.tfar;
}

bool HairScene::Occluded(const Vec3f& org, const Vec3f& dir, float tnear, float tfar, uint32_t skip_strand) const {
    SkipContext ctx = MakeSkipContext(skip_strand, segment_strand_.data());
    RTCRay ray = MakeRay(org, dir, tnear, tfar);
    rtcOccluded1(impl_->scene, &ctx.base, &ray);
    return ray.tfar < 0;  // Embree sets tfar = -inf on a hit
}

}  // namespace groomlight::render
