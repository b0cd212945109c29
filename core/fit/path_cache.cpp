#include "core/fit/path_cache.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/base/rng.h"
#include "core/bsdf/chiang_hair.h"
#include "core/bsdf/hair_frame.h"

namespace groomlight::fit {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kLocal = 10;  // sigma_a RGB, rotation xyz, beta_m, beta_n, alpha, eta
using D = bsdf::Dual<kLocal>;

// Per-point sigma_a and rotation under the current parameters (what the renderer's material
// holds), so that vertex values interpolate along segments exactly as in render::RenderImage.
struct PointValues {
    std::vector<Vec3d> sigma, rotation;
};

PointValues ComputePointValues(const EngineContext& ctx, const Stage1Params& params) {
    PointValues pv;
    size_t n = ctx.point_uvw.size();
    pv.sigma.resize(n);
    pv.rotation.resize(n);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t p = r.begin(); p < r.end(); ++p) {
            pv.sigma[p] = params.SigmaAt(VolumeStencil(params.sigma_size(), ctx.point_uvw[p]));
            pv.rotation[p] = params.RotationAt(VolumeStencil(params.rotation_size(), ctx.point_uvw[p]));
        }
    });
    return pv;
}

// The shading of a hair vertex under the current parameters, on scalar T (double or D).
template <typename T>
struct VertexShading {
    bsdf::HairFrame<T> frame;
    std::optional<bsdf::ChiangHair<T>> bsdf;
    Vec3<T> wo_local;
};

template <typename T>
VertexShading<T> Shade(const CacheVertex& v, const Stage1Params& params, const PointValues& pv) {
    auto lerp = [&](const std::vector<Vec3d>& a) { return a[v.point] * (1.0 - v.u) + a[v.point + 1] * double(v.u); };
    Vec3d sig = lerp(pv.sigma), rot = lerp(pv.rotation);
    auto var = [](double value, int index) {
        if constexpr (std::is_same_v<T, double>) { (void)index; return value; }
        else return T::Variable(value, index);
    };
    Vec3<T> s(var(sig.x, 0), var(sig.y, 1), var(sig.z, 2));
    Vec3<T> r(var(rot.x, 3), var(rot.y, 4), var(rot.z, 5));
    VertexShading<T> out;
    bsdf::HairFrame<T> base = bsdf::HairFrame<T>::FromTangentNormal(Vec3<T>(Vec3d(v.tangent)), Vec3<T>(Vec3d(v.normal)));
    out.frame = base.Rotated(r);
    out.bsdf.emplace(T(double(v.h)), var(params.eta(), 9), s, var(params.beta_m(), 6), var(params.beta_n(), 7),
                     var(params.alpha_degrees(), 8));
    out.wo_local = out.frame.ToLocal(Vec3<T>(Vec3d(v.wo)));
    return out;
}

template <typename T>
Vec3<T> EvalF(const VertexShading<T>& s, const Vec3f& wi_world) {
    return s.bsdf->EvalProjected(s.wo_local, s.frame.ToLocal(Vec3<T>(Vec3d(wi_world))));
}

// Light k's radiance scale at a vertex (I_k / d^2) and direction; false when behind/at the light.
bool LightAt(const EngineContext& ctx, size_t k, const Vec3f& origin, Vec3f& wi, double& g) {
    Vec3f to = Vec3f(ctx.lights[k].position) - origin;
    float d2 = LengthSquared(to);
    if (!(d2 > 0)) return false;
    wi = to / std::sqrt(d2);
    g = 1.0 / d2;
    return true;
}

constexpr size_t kBlockPixels = 128;

}  // namespace

size_t CameraCache::bytes() const {
    return vertices_.size() * sizeof(CacheVertex) + visibility_.size() * 8 + paths_.size() * sizeof(CachedPath) +
           pixel_begin_.size() * 4;
}

CameraCache CameraCache::Build(const EngineContext& ctx, const Stage1Params& params, const capture::Camera& camera,
                               size_t camera_index, int spp, uint64_t seed, const std::vector<bool>* lights) {
    CameraCache cache;
    cache.camera_index_ = camera_index;
    cache.width_ = camera.width;
    cache.height_ = camera.height;
    cache.spp_ = spp;
    cache.words_ = (ctx.lights.size() + 63) / 64;
    PointValues pv = ComputePointValues(ctx, params);
    size_t npix = size_t(camera.width) * size_t(camera.height);
    size_t blocks = (npix + kBlockPixels - 1) / kBlockPixels;
    struct Block {
        std::vector<CacheVertex> vertices;
        std::vector<uint64_t> visibility;
        std::vector<CachedPath> paths;
        std::vector<uint32_t> pixel_paths;
    };
    std::vector<Block> out(blocks);
    Vec3f eye(camera.Position());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks, 1), [&](const tbb::blocked_range<size_t>& br) {
        for (size_t b = br.begin(); b < br.end(); ++b) {
            Block& blk = out[b];
            for (size_t pixel = b * kBlockPixels; pixel < std::min(npix, (b + 1) * kBlockPixels); ++pixel) {
                int x = int(pixel % size_t(camera.width)), y = int(pixel / size_t(camera.width));
                uint32_t before = uint32_t(blk.paths.size());
                for (int s = 0; s < spp; ++s) {
                    Pcg32 rng(HashCombine(seed, pixel), uint64_t(s));
                    Vec3f org = eye;
                    // The renderer's order of random numbers (x jitter, then y), so that a cache and
                    // a render with one seed trace the same paths.
                    double jx = rng.NextDouble(), jy = rng.NextDouble();
                    Vec3f dir(camera.PixelDirection(x + jx - 0.5, y + jy - 0.5));
                    uint32_t skip = render::kNoStrand;
                    CachedPath path{uint32_t(pixel), uint32_t(blk.vertices.size()), 0, uint32_t(s)};
                    Vec3f beta(1, 1, 1);
                    for (int depth = 0; depth < ctx.max_bounces; ++depth) {
                        render::SurfaceHit hit = ctx.scene->Intersect(org, dir, 0.f, INFINITY, skip);
                        if (hit.kind == render::SurfaceHit::Kind::kNone) break;
                        CacheVertex v;
                        v.hair = hit.kind == render::SurfaceHit::Kind::kHair;
                        v.point = hit.point;
                        v.u = hit.u;
                        v.h = hit.h;
                        v.tangent = hit.tangent;
                        v.normal = hit.normal;
                        v.wo = -Normalize(dir);
                        uint32_t self = v.hair ? hit.strand : render::kNoStrand;
                        v.position = v.hair ? hit.position : hit.position + hit.normal * 1e-5f;
                        // One visibility bit per light.
                        size_t vis0 = blk.visibility.size();
                        blk.visibility.resize(vis0 + cache.words_, 0);
                        for (size_t k = 0; k < ctx.lights.size(); ++k) {
                            if (lights && !(*lights)[k]) continue;
                            Vec3f wi;
                            double g;
                            if (!LightAt(ctx, k, v.position, wi, g)) continue;
                            float d = Length(Vec3f(ctx.lights[k].position) - v.position);
                            if (!v.hair && Dot(wi, hit.normal) <= 0) continue;
                            if (!ctx.scene->Occluded(v.position, wi, 0.f, d * (1 - 1e-4f), self))
                                blk.visibility[vis0 + k / 64] |= uint64_t(1) << (k % 64);
                        }
                        // Continuation sampled under theta_0.
                        bool last = depth + 1 >= ctx.max_bounces;
                        Vec3f weight;
                        if (!last) {
                            if (v.hair) {
                                VertexShading<double> sh = Shade<double>(v, params, pv);
                                auto smp = sh.bsdf->Sample(sh.wo_local, rng.NextDouble(), rng.NextDouble(),
                                                           rng.NextDouble(), rng.NextDouble());
                                if (smp.pdf > 0) {
                                    v.wi = Vec3f(sh.frame.FromLocal(smp.wi));
                                    v.pdf0 = float(smp.pdf);
                                    double c = std::abs(smp.wi.z);
                                    weight = Vec3f(Vec3d(smp.f.x, smp.f.y, smp.f.z) * (c / smp.pdf));
                                    v.has_next = true;
                                }
                            } else {
                                float u0 = rng.NextFloat(), u1 = rng.NextFloat();
                                float r = std::sqrt(u0), phi = float(2 * kPi) * u1;
                                Vec3f n = hit.normal;
                                Vec3f a = std::abs(n.x) < 0.9f ? Vec3f(1, 0, 0) : Vec3f(0, 1, 0);
                                Vec3f b1 = Normalize(Cross(a, n)), b2 = Cross(n, b1);
                                v.wi = b1 * (r * std::cos(phi)) + b2 * (r * std::sin(phi)) + n * std::sqrt(std::max(0.f, 1 - u0));
                                v.pdf0 = std::max(1e-8f, Dot(v.wi, n)) / float(kPi);
                                weight = ctx.head_albedo;
                                v.has_next = true;
                            }
                            if (v.has_next) {
                                beta = Mul(beta, weight);
                                v.lum0 = float(bsdf::Luminance(Vec3d(weight)));
                                if (depth + 1 >= ctx.rr_depth) {
                                    float q = std::min(0.95f, std::max({beta.x, beta.y, beta.z}));
                                    if (rng.NextFloat() >= q) v.has_next = false;
                                    else { v.rr = 1 / q; beta = beta / q; }
                                }
                                if (!(beta.x > 0 || beta.y > 0 || beta.z > 0)) v.has_next = false;
                            }
                        }
                        blk.vertices.push_back(v);
                        ++path.count;
                        if (!v.has_next) break;
                        org = v.position;
                        dir = v.wi;
                        skip = self;
                    }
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
        for (CachedPath p : blk.paths) { p.first += base; cache.paths_.push_back(p); }
        cache.vertices_.insert(cache.vertices_.end(), blk.vertices.begin(), blk.vertices.end());
        cache.visibility_.insert(cache.visibility_.end(), blk.visibility.begin(), blk.visibility.end());
        for (uint32_t n : blk.pixel_paths) cache.pixel_begin_.push_back(cache.pixel_begin_.back() + n);
    }
    return cache;
}

namespace {

// Contribution bookkeeping of one path for one light, on doubles, with the dual terms needed by
// the backward pass.
struct VertexTerms {
    Vec3d C;          ///< contribution of this vertex to the pixel (light k)
    Vec3d beta;       ///< throughput before this vertex
    Vec3d light;      ///< gain x I / d^2 x visibility
    D F[3];           ///< projected BSDF towards the light (per channel)
    D w[3];           ///< continuation weight f |cos| / pdf0 x rr (per channel)
    bool hair = false, lit = false, next = false;
};

}  // namespace

EngineResult EvaluateLoss(const EngineContext& ctx, const Stage1Params& params, const std::vector<LossImage>& batch,
                          LossKind kind, bool want_grad, bool decorrelate) {
    EngineResult result;
    PointValues pv = ComputePointValues(ctx, params);
    std::vector<double> grad_point_sigma, grad_point_rot;  // per point, 3 each
    std::array<double, 4> grad_globals{};
    std::vector<double> grad_gain(3 * ctx.lights.size(), 0.0);
    if (want_grad) {
        grad_point_sigma.assign(3 * ctx.point_uvw.size(), 0.0);
        grad_point_rot.assign(3 * ctx.point_uvw.size(), 0.0);
    }
    double spread_sum = 0;
    uint64_t spread_n = 0;
    for (const LossImage& img : batch) {
        const CameraCache& cache = *img.cache;
        size_t npix = size_t(cache.width()) * size_t(cache.height());
        size_t blocks = (npix + kBlockPixels - 1) / kBlockPixels;
        struct BlockOut {
            double loss = 0;
            size_t pixels = 0;
            uint64_t nonfinite = 0;
            double spread = 0;
            uint64_t spread_n = 0;
            Vec3d gain_grad;
            std::array<double, 4> globals{};
            // (vertex, local gradient) pairs, scattered to points after the parallel part.
            std::vector<std::pair<uint32_t, std::array<double, 6>>> vertex_grads;
        };
        std::vector<BlockOut> out(blocks);
        Vec3d gain(params.Gain(img.light, 0), params.Gain(img.light, 1), params.Gain(img.light, 2));
        Vec3d intensity = ctx.lights[img.light].intensity;
        double inv_spp = 1.0 / cache.spp();
        tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks, 1), [&](const tbb::blocked_range<size_t>& br) {
            std::vector<VertexTerms> terms;
            for (size_t b = br.begin(); b < br.end(); ++b) {
                BlockOut& bo = out[b];
                for (size_t pixel = b * kBlockPixels; pixel < std::min(npix, (b + 1) * kBlockPixels); ++pixel) {
                    int x = int(pixel % size_t(cache.width())), y = int(pixel / size_t(cache.width()));
                    if (!(img.mask->at(x, y, 0) > 0.5f)) continue;
                    // Forward: every path of the pixel, value and dual terms.
                    Vec3d I, I_even, I_odd;
                    const bool split = decorrelate && cache.spp() >= 2;
                    size_t first_term = 0;
                    terms.clear();
                    std::vector<std::pair<size_t, size_t>> ranges;
                    for (uint32_t pi = cache.pixel_begin()[pixel]; pi < cache.pixel_begin()[pixel + 1]; ++pi) {
                        const CachedPath& path = cache.paths()[pi];
                        first_term = terms.size();
                        Vec3d beta(1, 1, 1);
                        for (uint32_t vi = path.first; vi < path.first + path.count; ++vi) {
                            const CacheVertex& v = cache.vertices()[vi];
                            VertexTerms t;
                            t.beta = beta;
                            t.hair = v.hair;
                            t.next = v.has_next;
                            std::optional<VertexShading<D>> sh;
                            if (v.hair) sh = Shade<D>(v, params, pv);
                            Vec3f wi;
                            double g = 0;
                            if (cache.Visible(vi, img.light) && LightAt(ctx, img.light, v.position, wi, g)) {
                                t.lit = true;
                                t.light = Mul(gain, intensity) * g;
                                Vec3<D> F;
                                if (v.hair) F = EvalF(*sh, wi);
                                else {
                                    double c = std::max(0.0, double(Dot(wi, v.normal))) / kPi;
                                    F = Vec3<D>(D(ctx.head_albedo.x * c), D(ctx.head_albedo.y * c), D(ctx.head_albedo.z * c));
                                }
                                for (int c = 0; c < 3; ++c) t.F[c] = F[size_t(c)];
                                t.C = Mul(Mul(beta, Vec3d(F.x.v, F.y.v, F.z.v)), t.light);
                            }
                            if (v.has_next) {
                                Vec3<D> w;
                                if (v.hair) w = EvalF(*sh, v.wi) * (double(v.rr) / double(v.pdf0));
                                else w = Vec3<D>(D(ctx.head_albedo.x * v.rr), D(ctx.head_albedo.y * v.rr), D(ctx.head_albedo.z * v.rr));
                                for (int c = 0; c < 3; ++c) t.w[c] = w[size_t(c)];
                                beta = Mul(beta, Vec3d(w.x.v, w.y.v, w.z.v));
                                if (v.hair && v.lum0 > 0) {
                                    double lum = bsdf::Luminance(Vec3d(w.x.v, w.y.v, w.z.v)) / v.rr;
                                    if (lum > 0) { double l = std::log(lum / v.lum0); bo.spread += l * l; ++bo.spread_n; }
                                }
                            }
                            I += t.C;
                            (path.sample % 2 ? I_odd : I_even) += t.C;
                            terms.push_back(t);
                        }
                        ranges.push_back({first_term, terms.size()});
                    }
                    I = I * inv_spp;
                    // Halves, each an estimate of the pixel on its own (even: ceil(spp/2) samples).
                    double n_even = double((cache.spp() + 1) / 2), n_odd = double(cache.spp() / 2);
                    Vec3d I_adjoint = split ? I_even / n_even : I;
                    double derivative_scale = split ? 1.0 / n_odd : inv_spp;
                    if (!IsFinite(I)) { ++bo.nonfinite; continue; }
                    // Loss and its adjoint per channel.
                    Vec3d adj;
                    for (int c = 0; c < 3; ++c) {
                        double r = img.exposure * I[size_t(c)] - img.observed->at(x, y, c);
                        double ra = img.exposure * I_adjoint[size_t(c)] - img.observed->at(x, y, c);
                        if (kind == LossKind::kL1) { bo.loss += std::abs(r); adj[size_t(c)] = (ra > 0) - (ra < 0); }
                        else { bo.loss += r * r; adj[size_t(c)] = 2 * ra; }
                        adj[size_t(c)] *= img.exposure * derivative_scale;
                    }
                    ++bo.pixels;
                    if (!want_grad) continue;
                    // d/d raw gain = sum_c adj_c I_c (gain = exp(raw)), per light.
                    Vec3d I_derivative = split ? I_odd : I / inv_spp;  // unnormalised sum of the derivative half
                    for (int c = 0; c < 3; ++c) bo.gain_grad[size_t(c)] += adj[size_t(c)] * I_derivative[size_t(c)];
                    // Backward along each path: suffix sums of contributions after each vertex.
                    size_t pi = cache.pixel_begin()[pixel];
                    for (auto [t0, t1] : ranges) {
                        const CachedPath& path = cache.paths()[pi++];
                        if (split && path.sample % 2 == 0) continue;
                        Vec3d suffix;
                        for (size_t ti = t1; ti-- > t0;) {
                            const VertexTerms& t = terms[ti];
                            const CacheVertex& v = cache.vertices()[path.first + (ti - t0)];
                            std::array<double, kLocal> local{};
                            for (int c = 0; c < 3; ++c) {
                                double a = adj[size_t(c)];
                                if (a == 0) continue;
                                if (t.lit) {
                                    double s = a * t.beta[size_t(c)] * t.light[size_t(c)];
                                    for (int j = 0; j < kLocal; ++j) local[size_t(j)] += s * t.F[c].d[size_t(j)];
                                }
                                if (t.next && t.w[c].v != 0 && suffix[size_t(c)] != 0) {
                                    double s = a * suffix[size_t(c)] / t.w[c].v;
                                    for (int j = 0; j < kLocal; ++j) local[size_t(j)] += s * t.w[c].d[size_t(j)];
                                }
                            }
                            suffix += t.C;
                            if (!t.hair) continue;
                            bool finite = true;
                            for (double g : local) finite &= std::isfinite(g);
                            if (!finite) { ++bo.nonfinite; continue; }
                            for (int j = 0; j < 4; ++j) bo.globals[size_t(j)] += local[size_t(6 + j)];
                            std::array<double, 6> sr;
                            for (int j = 0; j < 6; ++j) sr[size_t(j)] = local[size_t(j)];
                            bo.vertex_grads.push_back({path.first + uint32_t(ti - t0), sr});
                            (void)v;
                        }
                    }
                }
            }
        });
        double loss = 0;
        size_t pixels = 0;
        for (const BlockOut& bo : out) { loss += bo.loss; pixels += bo.pixels; }
        double norm = pixels ? 1.0 / (3.0 * double(pixels) * double(batch.size())) : 0.0;
        result.loss += loss * norm;
        for (const BlockOut& bo : out) {
            result.nonfinite += bo.nonfinite;
            spread_sum += bo.spread;
            spread_n += bo.spread_n;
            if (!want_grad) continue;
            for (int c = 0; c < 3; ++c) grad_gain[3 * img.light + size_t(c)] += bo.gain_grad[size_t(c)] * norm;
            for (int j = 0; j < 4; ++j) grad_globals[size_t(j)] += bo.globals[size_t(j)] * norm;
            for (const auto& [vi, g] : bo.vertex_grads) {
                const CacheVertex& v = cache.vertices()[vi];
                for (int c = 0; c < 3; ++c) {
                    grad_point_sigma[3 * v.point + size_t(c)] += (1 - v.u) * g[size_t(c)] * norm;
                    grad_point_sigma[3 * (v.point + 1) + size_t(c)] += v.u * g[size_t(c)] * norm;
                    grad_point_rot[3 * v.point + size_t(c)] += (1 - v.u) * g[size_t(3 + c)] * norm;
                    grad_point_rot[3 * (v.point + 1) + size_t(c)] += v.u * g[size_t(3 + c)] * norm;
                }
            }
        }
    }
    result.log_weight_spread = spread_n ? std::sqrt(spread_sum / double(spread_n)) : 0.0;
    if (!want_grad) return result;
    // Chain rule to the raw parameters: points -> texels (stencil weights) -> raw (exp, tanh).
    result.grad.assign(params.size(), 0.0);
    for (int j = 0; j < 4; ++j) result.grad[size_t(j)] = grad_globals[size_t(j)] * params.GlobalJacobian(j);
    for (size_t p = 0; p < ctx.point_uvw.size(); ++p) {
        bool any_s = grad_point_sigma[3 * p] != 0 || grad_point_sigma[3 * p + 1] != 0 || grad_point_sigma[3 * p + 2] != 0;
        bool any_r = grad_point_rot[3 * p] != 0 || grad_point_rot[3 * p + 1] != 0 || grad_point_rot[3 * p + 2] != 0;
        if (any_s) {
            Stencil s = VolumeStencil(params.sigma_size(), ctx.point_uvw[p]);
            for (size_t k = 0; k < 8; ++k)
                for (int c = 0; c < 3; ++c)
                    result.grad[params.sigma_offset() + 3 * s.texel[k] + size_t(c)] +=
                        grad_point_sigma[3 * p + size_t(c)] * s.weight[k] * params.SigmaTexel(s.texel[k], c);
        }
        if (any_r) {
            Stencil s = VolumeStencil(params.rotation_size(), ctx.point_uvw[p]);
            for (size_t k = 0; k < 8; ++k)
                for (int c = 0; c < 3; ++c)
                    result.grad[params.rotation_offset() + 3 * s.texel[k] + size_t(c)] +=
                        grad_point_rot[3 * p + size_t(c)] * s.weight[k] * params.RotationJacobian(s.texel[k], c);
        }
    }
    for (size_t i = 0; i < grad_gain.size(); ++i) result.grad[params.gain_offset() + i] = grad_gain[i];
    return result;
}

capture::Image EstimateImage(const EngineContext& ctx, const Stage1Params& params, const CameraCache& cache,
                             size_t light) {
    PointValues pv = ComputePointValues(ctx, params);
    capture::Image image(cache.width(), cache.height(), 3);
    Vec3d gain(params.Gain(light, 0), params.Gain(light, 1), params.Gain(light, 2));
    Vec3d scale = Mul(gain, ctx.lights[light].intensity) / double(cache.spp());
    size_t npix = size_t(cache.width()) * size_t(cache.height());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, npix, kBlockPixels), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t pixel = r.begin(); pixel < r.end(); ++pixel) {
            Vec3d I;
            for (uint32_t pi = cache.pixel_begin()[pixel]; pi < cache.pixel_begin()[pixel + 1]; ++pi) {
                const CachedPath& path = cache.paths()[pi];
                Vec3d beta(1, 1, 1);
                for (uint32_t vi = path.first; vi < path.first + path.count; ++vi) {
                    const CacheVertex& v = cache.vertices()[vi];
                    std::optional<VertexShading<double>> sh;
                    if (v.hair) sh = Shade<double>(v, params, pv);
                    Vec3f wi;
                    double g = 0;
                    if (cache.Visible(vi, light) && LightAt(ctx, light, v.position, wi, g)) {
                        Vec3d F = v.hair ? EvalF(*sh, wi)
                                         : Vec3d(ctx.head_albedo) * (std::max(0.0, double(Dot(wi, v.normal))) / kPi);
                        I += Mul(beta, F) * g;
                    }
                    if (!v.has_next) break;
                    Vec3d w = v.hair ? EvalF(*sh, v.wi) * (double(v.rr) / double(v.pdf0)) : Vec3d(ctx.head_albedo) * double(v.rr);
                    beta = Mul(beta, w);
                }
            }
            I = Mul(I, scale);
            size_t x = pixel % size_t(cache.width()), y = pixel / size_t(cache.width());
            for (int c = 0; c < 3; ++c) image.at(int(x), int(y), c) = IsFinite(I) ? float(I[size_t(c)]) : 0.f;
        }
    });
    return image;
}

}  // namespace groomlight::fit
