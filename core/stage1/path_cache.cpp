#include "core/stage1/path_cache.h"

#include "core/render/head_texture.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/base/rng.h"
#include "core/bsdf/chiang_hair.h"
#include "core/bsdf/hair_frame.h"
#include "core/parallel/communicator.h"
#include "core/render/hair_shading.h"
#include "core/render/path_sampler.h"

namespace groomlight::stage1 {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kLocal = kVertexSlots;
// The registry's derivative slots of a vertex.
const int kSlotSigma = InfoOf(ParamId::kSigmaA).slot, kSlotRotation = InfoOf(ParamId::kRotation).slot;
const int kSlotBetaM = InfoOf(ParamId::kBetaM).slot, kSlotBetaN = InfoOf(ParamId::kBetaN).slot;
const int kSlotAlpha = InfoOf(ParamId::kAlpha).slot, kSlotEta = InfoOf(ParamId::kEta).slot;
using D = bsdf::Dual<kLocal>;

// Per-point sigma_a and rotation under the current parameters (what the renderer's material
// holds), so that vertex values interpolate along segments exactly as in render::RenderImage.
struct PointValues {
    std::vector<Vec3d> sigma, rotation;
};

// Texel values (and d value / d raw) of a volume, evaluated once per call rather than per point.
struct TexelValues {
    std::vector<Vec3d> value, jacobian;
};

TexelValues SigmaTexels(const Stage1Params& p) {
    TexelValues t;
    t.value = p.SigmaTexelValues();
    t.jacobian = t.value;  // d exp(x) / dx = exp(x)
    return t;
}

TexelValues RotationTexels(const Stage1Params& p) {
    TexelValues t;
    t.value = p.RotationTexelValues();
    for (size_t i = 0; i < t.value.size(); ++i)
        t.jacobian.emplace_back(p.RotationJacobian(i, 0), p.RotationJacobian(i, 1), p.RotationJacobian(i, 2));
    return t;
}

Stencil StencilOf(const std::vector<Stencil>& cached, const VolumeSize& size, const EngineContext& ctx, size_t p) {
    return PointStencil(cached, size, ctx.point_uvw, p);
}

PointValues ComputePointValues(const EngineContext& ctx, const Stage1Params& params) {
    PointValues pv;
    size_t n = ctx.point_uvw.size();
    pv.sigma.resize(n);
    pv.rotation.resize(n);
    TexelValues sig = SigmaTexels(params), rot = RotationTexels(params);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t p = r.begin(); p < r.end(); ++p) {
            pv.sigma[p] = InterpolateTexels(StencilOf(ctx.sigma_stencils, params.sigma_size(), ctx, p), sig.value);
            pv.rotation[p] =
                InterpolateTexels(StencilOf(ctx.rotation_stencils, params.rotation_size(), ctx, p), rot.value);
        }
    });
    return pv;
}

// The shading of a hair vertex under the current parameters on dual numbers: the gradient
// pass's counterpart of render::ShadeVertex, with a derivative slot for every input.
struct DualShading {
    bsdf::HairFrame<D> frame;
    std::optional<bsdf::ChiangHair<D>> bsdf;
    bsdf::ChiangHair<D>::Outgoing outgoing;  ///< wo's share, once for every light
};

using DualLobes = bsdf::ChiangHair<D>::LobeConstants;

// The global roughness and tilt's share of the BSDF, once per evaluation rather than per vertex.
DualLobes LobesOf(const Stage1Params& params) {
    return DualLobes(D::Variable(params.beta_m(), kSlotBetaM), D::Variable(params.beta_n(), kSlotBetaN),
                     D::Variable(params.alpha_degrees(), kSlotAlpha));
}

DualShading Shade(const CacheVertex& v, const Stage1Params& params, const PointValues& pv, const DualLobes& lobes) {
    auto lerp = [&](const std::vector<Vec3d>& a) { return a[v.point] * (1.0 - v.u) + a[v.point + 1] * double(v.u); };
    Vec3d sig = lerp(pv.sigma), rot = lerp(pv.rotation);
    Vec3<D> s(D::Variable(sig.x, kSlotSigma), D::Variable(sig.y, kSlotSigma + 1), D::Variable(sig.z, kSlotSigma + 2));
    DualShading out;
    auto base = bsdf::HairFrame<double>::FromTangentNormal(Vec3d(v.tangent), Vec3d(v.normal));
    // The frame depends on the rotation's 3 slots only: rotate on Dual<3>, widen into its slots.
    using R = bsdf::Dual<3>;
    Vec3<R> r3(R::Variable(rot.x, 0), R::Variable(rot.y, 1), R::Variable(rot.z, 2));
    bsdf::HairFrame<R> f3 = bsdf::HairFrame<R>{Vec3<R>(base.x), Vec3<R>(base.y), Vec3<R>(base.z)}.Rotated(r3);
    auto widen = [](const Vec3<R>& a) {
        return Vec3<D>(bsdf::Widen<kLocal>(a.x, kSlotRotation), bsdf::Widen<kLocal>(a.y, kSlotRotation),
                       bsdf::Widen<kLocal>(a.z, kSlotRotation));
    };
    out.frame = {widen(f3.x), widen(f3.y), widen(f3.z)};
    out.bsdf.emplace(D(double(v.h)), D::Variable(params.eta(), kSlotEta), s, lobes);
    out.outgoing = out.bsdf->Prepare(out.frame.ToLocal(Vec3<D>(Vec3d(v.wo))));
    return out;
}

Vec3<D> EvalF(const DualShading& s, const Vec3f& wi_world) {
    return s.bsdf->EvalProjected(s.outgoing, s.frame.ToLocal(Vec3<D>(Vec3d(wi_world))));
}

constexpr size_t kBlockPixels = 128;

}  // namespace

PixelShare EngineContext::share() const { return parallel::ShareOf(comm); }

void PrepareStencils(EngineContext& ctx, const Stage1Params& params) {
    ctx.sigma_stencils.resize(ctx.point_uvw.size());
    ctx.rotation_stencils.resize(ctx.point_uvw.size());
    for (size_t p = 0; p < ctx.point_uvw.size(); ++p) {
        ctx.sigma_stencils[p] = VolumeStencil(params.sigma_size(), ctx.point_uvw[p]);
        ctx.rotation_stencils[p] = VolumeStencil(params.rotation_size(), ctx.point_uvw[p]);
    }
}

size_t CameraCache::bytes() const {
    return vertices_.size() * sizeof(CacheVertex) + visibility_.size() * 8 + paths_.size() * sizeof(CachedPath) +
        pixel_begin_.size() * 4;
}

render::SurfaceHit CacheVertex::AsHit() const {
    render::SurfaceHit hit;
    hit.kind = hair ? render::SurfaceHit::Kind::kHair : render::SurfaceHit::Kind::kHead;
    hit.position = position;
    hit.point = point;
    hit.u = u;
    (hair ? hit.h : hit.v) = h;
    hit.tangent = tangent;
    hit.normal = normal;
    return hit;
}

namespace {

// The cache's visitor of the shared walk: every vertex with one visibility bit per light
// (`lights`, when given, limits the shadow rays to the lights marked true), and the
// continuation the walk sampled from it.
class PathRecorder {
public:
    struct Out {
        std::vector<CacheVertex> vertices;
        std::vector<uint64_t> visibility;
    };
    PathRecorder(const EngineContext& ctx, size_t words, const std::vector<bool>* lights, Out& out)
        : ctx_(ctx), words_(words), lights_(lights), out_(out) {}

    void Ray(int) {}
    void Miss(const Vec3f&, const Vec3f&, float) {}

    void Vertex(const render::PathVertex& pv, Pcg32&) {
        const render::SurfaceHit& hit = *pv.hit;
        CacheVertex v;
        v.hair = pv.shading->hair;
        v.point = hit.point;
        v.u = hit.u;
        v.h = v.hair ? hit.h : hit.v;
        v.tangent = hit.tangent;
        v.normal = hit.normal;
        v.wo = pv.wo;
        v.position = pv.origin;
        const size_t vis0 = out_.visibility.size();
        out_.visibility.resize(vis0 + words_, 0);
        for (size_t k = 0; k < ctx_.lights.size(); ++k) {
            if (lights_ && !(*lights_)[k]) continue;
            render::LightPath lp = render::ToLight(v.position, ctx_.lights[k].position);
            if (!lp.ok || (!v.hair && Dot(lp.wi, hit.normal) <= 0)) continue;
            if (!ctx_.scene->Occluded(v.position, lp.wi, 0.f, lp.d * (1 - 1e-4f), pv.self))
                out_.visibility[vis0 + k / 64] |= uint64_t(1) << (k % 64);
        }
        out_.vertices.push_back(v);
    }

    void Step(const render::PathStep& step) {
        CacheVertex& v = out_.vertices.back();
        if (step.continuation.ok) {
            v.wi = step.continuation.wi;
            v.pdf0 = step.continuation.pdf;
            v.weight0 = step.continuation.weight;
            v.rr_probability = step.rr_probability;
        }
        v.has_next = step.alive;
    }

private:
    const EngineContext& ctx_;
    const size_t words_;
    const std::vector<bool>* lights_;
    Out& out_;
};

}  // namespace

CameraCache CameraCache::Build(const EngineContext& ctx, const Stage1Params& params, const capture::Camera& camera,
                               size_t camera_index, int spp, uint64_t seed, const std::vector<bool>* lights) {
    CameraCache cache;
    cache.camera_index_ = camera_index;
    cache.sampling_params_ = params;
    cache.width_ = camera.width;
    cache.height_ = camera.height;
    cache.spp_ = spp;
    cache.share_ = ctx.share();
    cache.words_ = (ctx.lights.size() + 63) / 64;
    const render::HairMaterial material = params.ToMaterial(ctx.point_uvw, ctx.sigma_stencils, ctx.rotation_stencils);
    const render::WalkSettings walk = ctx.walk(params);
    size_t npix = size_t(camera.width) * size_t(camera.height);
    size_t blocks = (npix + kBlockPixels - 1) / kBlockPixels;
    struct Block {
        PathRecorder::Out recorded;
        std::vector<CachedPath> paths;
        std::vector<uint32_t> pixel_paths;
    };
    std::vector<Block> out(blocks);
    Vec3f eye(camera.Position());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks, 1), [&](const tbb::blocked_range<size_t>& br) {
        for (size_t b = br.begin(); b < br.end(); ++b) {
            Block& blk = out[b];
            PathRecorder recorder(ctx, cache.words_, lights, blk.recorded);
            for (size_t pixel = b * kBlockPixels; pixel < std::min(npix, (b + 1) * kBlockPixels); ++pixel) {
                int x = int(pixel % size_t(camera.width)), y = int(pixel / size_t(camera.width));
                if (!cache.OwnsPixel(pixel)) {  // another rank's row
                    blk.pixel_paths.push_back(0);
                    continue;
                }
                uint32_t before = uint32_t(blk.paths.size());
                for (int s = 0; s < spp; ++s) {
                    // The renderer's pixel sample (x jitter, then y), then the shared walk.
                    Pcg32 rng(HashCombine(seed, pixel), uint64_t(s));
                    double jx = rng.NextDouble(), jy = rng.NextDouble();
                    Vec3f dir(camera.PixelDirection(x + jx - 0.5, y + jy - 0.5));
                    CachedPath path{uint32_t(pixel), uint32_t(blk.recorded.vertices.size()), 0, uint32_t(s)};
                    render::WalkCameraPath(*ctx.scene, material, walk, eye, dir, rng, recorder);
                    path.count = uint32_t(blk.recorded.vertices.size()) - path.first;
                    if (path.count) blk.paths.push_back(path);
                }
                blk.pixel_paths.push_back(uint32_t(blk.paths.size()) - before);
            }
        }
    });
    // Concatenate the blocks in order (vertex indices shift by the block's base).
    cache.pixel_begin_.push_back(0);
    for (Block& blk : out) {
        uint32_t base = uint32_t(cache.vertices_.size());
        for (CachedPath p : blk.paths) {
            p.first += base;
            cache.paths_.push_back(p);
        }
        const PathRecorder::Out& rec = blk.recorded;
        cache.vertices_.insert(cache.vertices_.end(), rec.vertices.begin(), rec.vertices.end());
        cache.visibility_.insert(cache.visibility_.end(), rec.visibility.begin(), rec.visibility.end());
        for (uint32_t n : blk.pixel_paths) cache.pixel_begin_.push_back(cache.pixel_begin_.back() + n);
    }
    return cache;
}

namespace {

// One light of a camera group: where its terms go.
struct GroupLight {
    const LossImage* image = nullptr;
    Vec3d scale;  ///< gain x intensity
    double norm = 0;  ///< 1 / (3 x masked pixels x images in the batch)
};

// Per vertex of one path: what the backward pass needs, shared by the group's lights.
struct VertexState {
    Vec3d beta;  ///< throughput before the vertex
    D w[3];  ///< continuation weight f |cos| / pdf0 x rr (per channel)
    bool hair = false, next = false;
    uint32_t vertex = 0;
    uint32_t sample = 0;
};

// Per vertex and light.
struct LightTerm {
    Vec3d C;  ///< contribution (beta x F x light x g)
    Vec3d light;  ///< scale x g (zero when not visible)
    D F[3];
};

struct BlockOut {
    std::vector<double> loss;  ///< per group light
    std::vector<uint64_t> pixels;  ///< per group light
    uint64_t nonfinite = 0;
    double spread = 0;
    uint64_t spread_n = 0;
    std::vector<Vec3d> gain_grad;  ///< per group light
    std::array<double, 4> globals{};
    Vec3d head;  ///< d loss / d head albedo
    std::vector<std::pair<uint32_t, std::array<double, 6>>> vertex_grads;
};

// What one pixel's evaluation keeps between its forward and backward passes (per thread).
struct PixelScratch {
    std::vector<VertexState> states;
    std::vector<LightTerm> terms;  // states.size() x lights
    std::vector<std::pair<size_t, size_t>> ranges;  // each path's states
    std::vector<Vec3d> I, path_sum, path_adj;  // per light; path_sum per path and light
    std::vector<char> active;  // per light: the pixel is in its mask
};

// All lights of one camera in a single pass over its cached paths: shading and continuation
// weights are evaluated once per vertex, only F is per light (the OLAT sharing of DESIGN 4.3).
class GroupEvaluator {
public:
    GroupEvaluator(const EngineContext& ctx, const Stage1Params& params, const PointValues& pv,
                   const CameraCache& cache, const std::vector<GroupLight>& lights, LossKind kind, bool want_grad,
                   bool decorrelate)
        : ctx_(ctx), params_(params), pv_(pv), cache_(cache), lights_(lights), kind_(kind), want_grad_(want_grad),
          split_(decorrelate && cache.spp() >= 2), inv_spp_(1.0 / cache.spp()), lobes_(LobesOf(params)),
          head_(Vec3f(params.HeadAlbedo())) {}

    void Run(std::vector<BlockOut>& out) const {
        const size_t npix = size_t(cache_.width()) * size_t(cache_.height());
        const size_t blocks = (npix + kBlockPixels - 1) / kBlockPixels, nl = lights_.size();
        out.assign(blocks, BlockOut{});
        tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks, 1), [&](const tbb::blocked_range<size_t>& br) {
            PixelScratch sc;
            sc.I.resize(nl);
            sc.path_adj.resize(nl);
            sc.active.resize(nl);
            for (size_t b = br.begin(); b < br.end(); ++b) {
                BlockOut& bo = out[b];
                bo.loss.assign(nl, 0.0);
                bo.pixels.assign(nl, 0);
                bo.gain_grad.assign(nl, Vec3d());
                for (size_t pixel = b * kBlockPixels; pixel < std::min(npix, (b + 1) * kBlockPixels); ++pixel)
                    if (cache_.OwnsPixel(pixel)) Pixel(pixel, sc, bo);
            }
        });
    }

private:
    void Pixel(size_t pixel, PixelScratch& sc, BlockOut& bo) const {
        const int x = int(pixel % size_t(cache_.width())), y = int(pixel / size_t(cache_.width()));
        bool any = false;
        for (size_t k = 0; k < lights_.size(); ++k)
            any |= (sc.active[k] = lights_[k].image->mask->at(x, y, 0) > 0.5f) != 0;
        if (!any) return;
        Forward(pixel, sc, bo);
        const bool any_adjoint = Loss(x, y, sc, bo);
        if (want_grad_ && any_adjoint) Backward(x, y, sc, bo);
    }

    // Forward over every path of the pixel: per vertex the throughput, the continuation weight
    // and, per light, F and the contribution.
    void Forward(size_t pixel, PixelScratch& sc, BlockOut& bo) const {
        const size_t nl = lights_.size();
        sc.states.clear();
        sc.terms.clear();
        sc.ranges.clear();
        std::fill(sc.I.begin(), sc.I.end(), Vec3d());
        sc.path_sum.clear();
        for (uint32_t pi = cache_.pixel_begin()[pixel]; pi < cache_.pixel_begin()[pixel + 1]; ++pi) {
            const CachedPath& path = cache_.paths()[pi];
            const size_t first = sc.states.size(), sum0 = sc.path_sum.size();
            sc.path_sum.resize(sum0 + nl, Vec3d());
            Vec3d beta(1, 1, 1);
            for (uint32_t vi = path.first; vi < path.first + path.count; ++vi)
                beta = ForwardVertex(vi, path.sample, beta, sum0, sc, bo);
            sc.ranges.push_back({first, sc.states.size()});
        }
    }

    // One vertex of the forward pass; returns the throughput after it.
    Vec3d ForwardVertex(uint32_t vi, uint32_t sample, Vec3d beta, size_t sum0, PixelScratch& sc, BlockOut& bo) const {
        const CacheVertex& v = cache_.vertices()[vi];
        VertexState st;
        st.beta = beta;
        st.hair = v.hair;
        st.next = v.has_next;
        st.vertex = vi;
        st.sample = sample;
        std::optional<DualShading> sh;
        if (v.hair) sh = Shade(v, params_, pv_, lobes_);
        const Vec3d albedo = v.hair ? Vec3d() : HeadAlbedoAt(v);  // once per vertex, as the hair's shading
        for (size_t k = 0; k < lights_.size(); ++k) {
            LightTerm t;
            const size_t light = lights_[k].image->light;
            const render::LightPath lp = sc.active[k] && cache_.Visible(vi, light)
                ? render::ToLight(v.position, ctx_.lights[light].position)
                : render::LightPath{};
            if (lp.ok) {
                t.light = lights_[k].scale * (1.0 / lp.d2);  // I_k / d^2
                Vec3<D> F;
                if (v.hair) F = EvalF(*sh, lp.wi);
                else {
                    double c = std::max(0.0, double(Dot(lp.wi, v.normal))) / kPi;
                    F = Vec3<D>(D(albedo.x * c), D(albedo.y * c), D(albedo.z * c));
                }
                for (int c = 0; c < 3; ++c) t.F[c] = F[size_t(c)];
                t.C = Mul(Mul(beta, Vec3d(F.x.v, F.y.v, F.z.v)), t.light);
                sc.I[k] += t.C;
                sc.path_sum[sum0 + k] += t.C;
            }
            sc.terms.push_back(t);
        }
        if (v.has_next) {
            Vec3<D> w;
            const float rr = v.rr();  // float, as the walk applied it
            if (v.hair) w = EvalF(*sh, v.wi) * (double(rr) / double(v.pdf0));
            else w = Vec3<D>(D(albedo.x * rr), D(albedo.y * rr), D(albedo.z * rr));
            for (int c = 0; c < 3; ++c) st.w[c] = w[size_t(c)];
            beta = Mul(beta, Vec3d(w.x.v, w.y.v, w.z.v));
            const float lum0 = float(bsdf::Luminance(Vec3d(v.weight0)));
            if (v.hair && lum0 > 0) {
                double lum = bsdf::Luminance(Vec3d(w.x.v, w.y.v, w.z.v)) / rr;
                if (lum > 0) {
                    double l = std::log(lum / lum0);
                    bo.spread += l * l;
                    ++bo.spread_n;
                }
            }
        }
        sc.states.push_back(st);
        return beta;
    }

    // The loss per light at the pixel; true when some light's estimate is finite. The adjoint
    // is per path (Backward, leave-one-out).
    bool Loss(int x, int y, PixelScratch& sc, BlockOut& bo) const {
        bool any_adjoint = false;
        for (size_t k = 0; k < lights_.size(); ++k) {
            if (!sc.active[k]) continue;
            Vec3d Ik = sc.I[k] * inv_spp_;
            if (!IsFinite(Ik)) {
                ++bo.nonfinite;
                sc.active[k] = 0;
                continue;
            }
            const LossImage& img = *lights_[k].image;
            for (int c = 0; c < 3; ++c) {
                double r = img.exposure * Ik[size_t(c)] - img.observed->at(x, y, c);
                bo.loss[k] += kind_ == LossKind::kL1 ? std::abs(r) : r * r;
            }
            ++bo.pixels[k];
            any_adjoint = true;
        }
        return any_adjoint;
    }

    // d loss / d I at the estimate of the pixel without path `path_index`: independent of that
    // sample's own derivative, so the product is unbiased for a loss linear in its adjoint (L2),
    // and every sample serves both roles.
    void AdjointFor(int x, int y, size_t path_index, PixelScratch& sc) const {
        for (size_t k = 0; k < lights_.size(); ++k) {
            sc.path_adj[k] = Vec3d();
            if (!sc.active[k]) continue;
            const LossImage& img = *lights_[k].image;
            Vec3d Ia = split_ ? (sc.I[k] - sc.path_sum[path_index * lights_.size() + k]) / double(cache_.spp() - 1)
                              : sc.I[k] * inv_spp_;
            for (int c = 0; c < 3; ++c) {
                double ra = img.exposure * Ia[size_t(c)] - img.observed->at(x, y, c);
                double a = kind_ == LossKind::kL1 ? double((ra > 0) - (ra < 0)) : 2 * ra;
                sc.path_adj[k][size_t(c)] = a * img.exposure * inv_spp_ * lights_[k].norm;
            }
        }
    }

    // Backward along each path: per light, the suffix of contributions after a vertex.
    void Backward(int x, int y, PixelScratch& sc, BlockOut& bo) const {
        const size_t nl = lights_.size();
        for (size_t ri = 0; ri < sc.ranges.size(); ++ri) {
            auto [s0, s1] = sc.ranges[ri];
            if (s0 == s1) continue;
            AdjointFor(x, y, ri, sc);
            for (size_t k = 0; k < nl; ++k)  // d I / d raw gain = I (gain = exp(raw))
                for (int c = 0; c < 3; ++c)
                    bo.gain_grad[k][size_t(c)] += sc.path_adj[k][size_t(c)] * sc.path_sum[ri * nl + k][size_t(c)];
            std::vector<Vec3d> suffix(nl);
            for (size_t si = s1; si-- > s0;) BackwardVertex(si, sc, suffix, bo);
        }
    }

    void BackwardVertex(size_t si, const PixelScratch& sc, std::vector<Vec3d>& suffix, BlockOut& bo) const {
        const VertexState& st = sc.states[si];
        std::array<double, kLocal> local{};
        for (size_t k = 0; k < lights_.size(); ++k) {
            if (!sc.active[k]) continue;
            const LightTerm& t = sc.terms[si * lights_.size() + k];
            for (int c = 0; c < 3; ++c) {
                double a = sc.path_adj[k][size_t(c)];
                if (a == 0) continue;
                if (t.light[size_t(c)] != 0) {
                    double s = a * st.beta[size_t(c)] * t.light[size_t(c)];
                    for (int j = 0; j < kLocal; ++j) local[size_t(j)] += s * t.F[c].d[size_t(j)];
                }
                if (st.next && st.w[c].v != 0 && suffix[k][size_t(c)] != 0) {
                    double s = a * suffix[k][size_t(c)] / st.w[c].v;
                    for (int j = 0; j < kLocal; ++j) local[size_t(j)] += s * st.w[c].d[size_t(j)];
                }
            }
            // The head's terms are linear in its albedo per channel: d/d albedo = term / albedo.
            if (!st.hair)
                for (int c = 0; c < 3; ++c)
                    if (head_[size_t(c)] > 0)
                        bo.head[size_t(c)] += sc.path_adj[k][size_t(c)] *
                            (t.C[size_t(c)] + (st.next ? suffix[k][size_t(c)] : 0.0)) / head_[size_t(c)];
            suffix[k] += t.C;
        }
        if (!st.hair) return;
        bool finite = true;
        for (double g : local) finite &= std::isfinite(g);
        if (!finite) {
            ++bo.nonfinite;
            return;
        }
        for (int j = 0; j < Stage1Params::kGlobals; ++j)
            bo.globals[size_t(j)] += local[size_t(InfoOf(ParamId(j)).slot)];
        std::array<double, 6> sr;  // sigma_a RGB, then rotation xyz
        for (int j = 0; j < 3; ++j) {
            sr[size_t(j)] = local[size_t(kSlotSigma + j)];
            sr[size_t(3 + j)] = local[size_t(kSlotRotation + j)];
        }
        bo.vertex_grads.push_back({st.vertex, sr});
    }

    const EngineContext& ctx_;
    const Stage1Params& params_;
    const PointValues& pv_;
    const CameraCache& cache_;
    const std::vector<GroupLight>& lights_;
    const LossKind kind_;
    const bool want_grad_, split_;
    const double inv_spp_;
    const DualLobes lobes_;
    // The head's albedo at a vertex: the texture's there, else the (fitted or stated) uniform one.
    Vec3d HeadAlbedoAt(const CacheVertex& v) const {
        return ctx_.head_texture ? Vec3d(ctx_.head_texture->At(v.point, v.u, v.h)) : head_;
    }

    const Vec3d head_;  ///< the head's albedo (float, as the walk uses it)
};

size_t MaskedPixels(const capture::Image& mask) {
    size_t n = 0;
    for (float v : mask.pixels) n += v > 0.5f;
    return n;
}

// The gradients EvaluateLoss gathers per point and per group, before the chain rule.
struct PointGradients {
    const std::array<double, 4>& globals;
    const Vec3d& head;
    const std::vector<double>& gain;
    const std::vector<double>& point_sigma;  // per point, 3 each
    const std::vector<double>& point_rotation;
};

// Chain rule to the raw parameters: points -> texels (stencil weights) -> raw (exp, tanh).
std::vector<double> RawGradient(const EngineContext& ctx, const Stage1Params& params, const PointGradients& g) {
    std::vector<double> grad(params.size(), 0.0);
    for (int j = 0; j < 4; ++j) grad[size_t(j)] = g.globals[size_t(j)] * params.GlobalJacobian(j);
    TexelValues sig = SigmaTexels(params), rot = RotationTexels(params);
    // One scatter for both volumes: point gradient x stencil weight x d texel / d raw.
    auto scatter = [&](const std::vector<double>& point_grad, const std::vector<Stencil>& cached,
                       const VolumeSize& size, const TexelValues& texels, size_t offset) {
        for (size_t p = 0; p < ctx.point_uvw.size(); ++p) {
            if (point_grad[3 * p] == 0 && point_grad[3 * p + 1] == 0 && point_grad[3 * p + 2] == 0) continue;
            Stencil s = StencilOf(cached, size, ctx, p);
            for (size_t k = 0; k < 8; ++k)
                for (size_t c = 0; c < 3; ++c)
                    grad[offset + 3 * s.texel[k] + c] +=
                        point_grad[3 * p + c] * s.weight[k] * texels.jacobian[s.texel[k]][c];
        }
    };
    scatter(g.point_sigma, ctx.sigma_stencils, params.sigma_size(), sig, params.sigma_offset());
    scatter(g.point_rotation, ctx.rotation_stencils, params.rotation_size(), rot, params.rotation_offset());
    for (size_t i = 0; i < g.gain.size(); ++i) grad[params.gain_offset() + i] = g.gain[i];
    for (int c = 0; c < 3; ++c)
        grad[params.head_offset() + size_t(c)] = g.head[size_t(c)] * params.HeadAlbedoJacobian(c);
    return grad;
}

// With several ranks: the loss, counts and gradient summed over them (one reduction), so that
// every rank takes the same step.
void SumOverRanks(const EngineContext& ctx, EngineResult& result, double& spread_sum, uint64_t& spread_n) {
    if (!ctx.comm || ctx.comm->size() == 1) return;
    std::vector<double> sums{result.loss, double(result.nonfinite), spread_sum, double(spread_n)};
    sums.insert(sums.end(), result.grad.begin(), result.grad.end());
    ctx.comm->SumInPlace(sums);
    result.loss = sums[0];
    result.nonfinite = uint64_t(sums[1]);
    spread_sum = sums[2];
    spread_n = uint64_t(sums[3]);
    std::copy(sums.begin() + 4, sums.end(), result.grad.begin());
}

}  // namespace

EngineResult EvaluateLoss(const EngineContext& ctx, const Stage1Params& params, const std::vector<LossImage>& batch,
                          LossKind kind, bool want_grad, bool decorrelate) {
    EngineResult result;
    PointValues pv = ComputePointValues(ctx, params);
    std::vector<double> grad_point_sigma, grad_point_rot;  // per point, 3 each
    std::array<double, 4> grad_globals{};
    Vec3d grad_head;
    std::vector<double> grad_gain(3 * ctx.lights.size(), 0.0);
    if (want_grad) {
        grad_point_sigma.assign(3 * ctx.point_uvw.size(), 0.0);
        grad_point_rot.assign(3 * ctx.point_uvw.size(), 0.0);
    }
    double spread_sum = 0;
    uint64_t spread_n = 0;
    // Group the batch by camera cache, in order of first appearance (deterministic).
    std::vector<const CameraCache*> order;
    for (const LossImage& img : batch)
        if (std::find(order.begin(), order.end(), img.cache) == order.end()) order.push_back(img.cache);
    std::vector<BlockOut> out;
    for (const CameraCache* cache : order) {
        std::vector<GroupLight> group;
        for (const LossImage& img : batch) {
            if (img.cache != cache) continue;
            GroupLight gl;
            gl.image = &img;
            for (int c = 0; c < 3; ++c)
                gl.scale[size_t(c)] = params.Gain(img.light, c) * ctx.lights[img.light].intensity[size_t(c)];
            size_t masked = MaskedPixels(*img.mask);
            gl.norm = masked ? 1.0 / (3.0 * double(masked) * double(batch.size())) : 0.0;
            group.push_back(gl);
        }
        GroupEvaluator(ctx, params, pv, *cache, group, kind, want_grad, decorrelate).Run(out);
        for (const BlockOut& bo : out) {
            for (size_t k = 0; k < group.size(); ++k) result.loss += bo.loss[k] * group[k].norm;
            result.nonfinite += bo.nonfinite;
            spread_sum += bo.spread;
            spread_n += bo.spread_n;
            if (!want_grad) continue;
            for (size_t k = 0; k < group.size(); ++k)
                for (int c = 0; c < 3; ++c)
                    grad_gain[3 * group[k].image->light + size_t(c)] += bo.gain_grad[k][size_t(c)];
            for (int j = 0; j < 4; ++j) grad_globals[size_t(j)] += bo.globals[size_t(j)];
            grad_head += bo.head;
            for (const auto& [vi, g] : bo.vertex_grads) {
                const CacheVertex& v = cache->vertices()[vi];
                for (int c = 0; c < 3; ++c) {
                    grad_point_sigma[3 * v.point + size_t(c)] += (1 - v.u) * g[size_t(c)];
                    grad_point_sigma[3 * (v.point + 1) + size_t(c)] += v.u * g[size_t(c)];
                    grad_point_rot[3 * v.point + size_t(c)] += (1 - v.u) * g[size_t(3 + c)];
                    grad_point_rot[3 * (v.point + 1) + size_t(c)] += v.u * g[size_t(3 + c)];
                }
            }
        }
    }
    if (want_grad)
        result.grad = RawGradient(ctx, params, {grad_globals, grad_head, grad_gain, grad_point_sigma, grad_point_rot});
    SumOverRanks(ctx, result, spread_sum, spread_n);
    result.log_weight_spread = spread_n ? std::sqrt(spread_sum / double(spread_n)) : 0.0;
    return result;
}

namespace {

// A recorded continuation's weight under theta: the walk's weight scaled by f(theta) / f(theta_0)
// per channel (exactly the walk's weight at theta_0); the head's by the albedos' ratio.
Vec3f ReweightedContinuation(const CacheVertex& v, const render::VertexShading& at_theta,
                             const render::VertexShading& at_theta0) {
    auto scaled = [](float w0, double num, double den) { return den > 0 ? float(double(w0) * (num / den)) : 0.f; };
    Vec3d f, f0;
    if (v.hair) f = render::EvalHairProjected(at_theta, v.wi), f0 = render::EvalHairProjected(at_theta0, v.wi);
    else f = Vec3d(at_theta.head_albedo), f0 = Vec3d(at_theta0.head_albedo);
    return Vec3f(scaled(v.weight0.x, f.x, f0.x), scaled(v.weight0.y, f.y, f0.y), scaled(v.weight0.z, f.z, f0.z));
}

// One recorded path's radiance from `light`, accumulated as the renderer accumulates it.
Vec3f PathRadiance(const CameraCache& cache, const CachedPath& path, size_t light, const capture::PointLight& lit,
                   const render::HairMaterial& material, const render::HairMaterial& material0,
                   const render::WalkSettings& walk, const render::WalkSettings& walk0) {
    Vec3f L(0, 0, 0), beta(1, 1, 1);
    for (uint32_t vi = path.first; vi < path.first + path.count; ++vi) {
        const CacheVertex& v = cache.vertices()[vi];
        const render::SurfaceHit hit = v.AsHit();
        const render::VertexShading sh = render::ShadeVertex(hit, v.wo, material, walk.head_albedo, walk.head_texture);
        render::LightPath lp = render::ToLight(v.position, lit.position);
        if (cache.Visible(vi, light) && lp.ok) {
            float extra = 0;
            Vec3f F = render::EvalScattering(sh, lp.wi, nullptr, extra);
            if (F.x > 0 || F.y > 0 || F.z > 0) L += Mul(Mul(beta, F), Vec3f(lit.intensity)) / lp.d2;
        }
        if (!v.has_next) break;
        const render::VertexShading sh0 =
            render::ShadeVertex(hit, v.wo, material0, walk0.head_albedo, walk0.head_texture);
        beta = Mul(beta, ReweightedContinuation(v, sh, sh0)) / v.rr_probability;
    }
    return L;
}

}  // namespace

capture::Image EstimateImage(const EngineContext& ctx, const Stage1Params& params, const CameraCache& cache,
                             size_t light) {
    const render::HairMaterial material = params.ToMaterial(ctx.point_uvw, ctx.sigma_stencils, ctx.rotation_stencils);
    const render::HairMaterial material0 =
        cache.sampling_params().ToMaterial(ctx.point_uvw, ctx.sigma_stencils, ctx.rotation_stencils);
    const render::WalkSettings walk = ctx.walk(params), walk0 = ctx.walk(cache.sampling_params());
    const capture::PointLight lit = params.GainedLight(ctx.lights[light], light);
    capture::Image image(cache.width(), cache.height(), 3);
    const size_t npix = size_t(cache.width()) * size_t(cache.height());
    const double inv_spp = 1.0 / cache.spp();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, npix, kBlockPixels), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t pixel = r.begin(); pixel < r.end(); ++pixel) {
            Vec3d sum;
            for (uint32_t pi = cache.pixel_begin()[pixel]; pi < cache.pixel_begin()[pixel + 1]; ++pi) {
                Vec3f L = PathRadiance(cache, cache.paths()[pi], light, lit, material, material0, walk, walk0);
                if (IsFinite(L)) sum += Vec3d(L);  // the renderer zeroes what is not finite
            }
            const int x = int(pixel % size_t(cache.width())), y = int(pixel / size_t(cache.width()));
            for (int c = 0; c < 3; ++c) image.at(x, y, c) = float(sum[size_t(c)] * inv_spp);
        }
    });
    return image;
}

}  // namespace groomlight::stage1
