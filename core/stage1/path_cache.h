// The stage-1 gradient engine of DESIGN.md 4.3: camera sub-paths traced once per camera under
// the sampling parameters theta_0 and shared by all of that camera's lights (one shadow ray and
// one visibility bit per vertex and light); each iteration re-weights the stored paths under the
// current theta -- f(theta) over the stored pdf(theta_0), an unbiased estimator at any theta since
// stage 1 never changes intersections -- and differentiates them per vertex with the BSDF's dual
// type, accumulated as in path replay backpropagation (Vicini et al. 2021).
#pragma once

#include <cstdint>
#include <vector>

#include "core/base/pixel_share.h"
#include "core/base/status.h"
#include "core/capture/camera.h"
#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/stage1/stage1_params.h"
#include "core/render/hair_scene.h"
#include "core/render/walk_settings.h"

namespace groomlight::parallel {
class Communicator;
}

namespace groomlight::stage1 {

/// What every cache of a fit shares: the scene, lights, per-point (u, v, w) and the walk's depth.
/// (The head's albedo is a parameter: Stage1Params::HeadAlbedo.)
struct EngineContext {
    const render::HairScene* scene = nullptr;
    std::vector<capture::PointLight> lights;  ///< as written in the manifest (gains refine them)
    std::vector<Vec3f> point_uvw;  ///< scalp coordinates of every strand point
    int max_bounces = 4, rr_depth = 3;
    /// Per-point volume stencils (fixed for a fit: (u, v, w) never change); PrepareStencils
    /// fills them, and they are computed on the fly when absent.
    std::vector<Stencil> sigma_stencils, rotation_stencils;
    /// The ranks of a data-parallel fit: the caches hold this rank's rows only, and EvaluateLoss
    /// sums the loss and gradient over the ranks. Null: one process.
    const parallel::Communicator* comm = nullptr;
    /// The head's albedo texture when the capture states one (never fitted).
    const render::HeadTexture* head_texture = nullptr;
    PixelShare share() const;

    /// The walk the caches trace: the renderer's, with this context's bounces and the head
    /// albedo of `params` (or the context's texture).
    render::WalkSettings walk(const Stage1Params& params) const {
        render::WalkSettings w;
        w.max_bounces = max_bounces;
        w.rr_depth = rr_depth;
        w.head_albedo = Vec3f(params.HeadAlbedo());
        w.head_texture = head_texture;
        return w;
    }
};

void PrepareStencils(EngineContext& ctx, const Stage1Params& params);

/// What the walk visited at one vertex, under theta_0.
struct CacheVertex {
    bool hair = true;
    uint32_t point = 0;  ///< first point of the hit segment; the head: its triangle
    float u = 0, h = 0;  ///< the head: the barycentrics of the triangle's second and third vertices
    Vec3f position, tangent, normal, wo, wi;  ///< wi: sampled continuation (when has_next)
    Vec3f weight0;  ///< the walk's continuation weight F / pdf under theta_0
    float pdf0 = 0;  ///< pdf of wi under theta_0
    float rr_probability = 1;  ///< Russian roulette's survival probability after this vertex
    bool has_next = false;

    float rr() const { return 1 / rr_probability; }  ///< the factor roulette applied
    render::SurfaceHit AsHit() const;
};

struct CachedPath {
    uint32_t pixel = 0, first = 0, count = 0;
    uint32_t sample = 0;  ///< sample index in the pixel (even/odd halves decorrelate the gradient)
};

class CameraCache {
public:
    /// Traces `spp` paths per pixel of `camera` under `params`; `seed` makes it deterministic.
    /// `lights` (when given) limits the shadow rays to the lights marked true (re-trace mode).
    static CameraCache Build(const EngineContext& ctx, const Stage1Params& params, const capture::Camera& camera,
                             size_t camera_index, int spp, uint64_t seed, const std::vector<bool>* lights = nullptr);

    size_t camera_index() const { return camera_index_; }
    /// The parameters the paths were sampled under (theta_0).
    const Stage1Params& sampling_params() const { return sampling_params_; }
    int width() const { return width_; }
    int height() const { return height_; }
    int spp() const { return spp_; }
    /// Whether this rank traced the pixel (PixelShare); the others have no paths.
    bool OwnsPixel(size_t pixel) const { return share_.OwnsRow(int(pixel / size_t(width_))); }
    size_t num_vertices() const { return vertices_.size(); }
    size_t bytes() const;
    bool Visible(size_t vertex, size_t light) const {
        return (visibility_[vertex * words_ + light / 64] >> (light % 64)) & 1u;
    }
    const std::vector<CacheVertex>& vertices() const { return vertices_; }
    const std::vector<CachedPath>& paths() const { return paths_; }
    /// Paths of pixel p are paths()[pixel_begin[p], pixel_begin[p+1]).
    const std::vector<uint32_t>& pixel_begin() const { return pixel_begin_; }

private:
    size_t camera_index_ = 0;
    Stage1Params sampling_params_;
    int width_ = 0, height_ = 0, spp_ = 1;
    PixelShare share_;
    size_t words_ = 1;
    std::vector<CacheVertex> vertices_;
    std::vector<uint64_t> visibility_;
    std::vector<CachedPath> paths_;
    std::vector<uint32_t> pixel_begin_;
};

/// One image of the loss: a camera's cache, one light, the observed image and mask.
struct LossImage {
    const CameraCache* cache = nullptr;
    size_t light = 0;
    const capture::Image* observed = nullptr;  ///< RGB(A), radiance x exposure
    const capture::Image* mask = nullptr;  ///< one channel
    double exposure = 1.0;
};

enum class LossKind { kL1, kL2 };

struct EngineResult {
    double loss = 0;  ///< mean over the images of the mean per masked pixel and channel
    std::vector<double> grad;  ///< d loss / d raw parameter (empty when not requested)
    double log_weight_spread = 0;  ///< RMS of log(w(theta)/w(theta_0)) over continuation vertices
    uint64_t nonfinite = 0;  ///< non-finite vertex terms zeroed
};

/// Loss (and gradient) of a batch, by re-weighting the caches under `params`. Deterministic
/// whatever the thread count (fixed pixel blocks reduced in order); with several ranks, each
/// sums its rows and the ranks' sums are added (ctx.comm), the same on every rank. With spp >= 2 the loss's
/// adjoint comes from the even samples and the derivative of the image from the odd ones, so
/// that the noise of one does not correlate with the other (the same samples for both bias a
/// non-linear loss towards low-variance parameters).
EngineResult EvaluateLoss(const EngineContext& ctx, const Stage1Params& params, const std::vector<LossImage>& batch,
                          LossKind kind, bool want_grad, bool decorrelate = true);

/// The re-weighted estimate of one image (RGB), for validation and tests: the renderer's
/// accumulation over the recorded paths, each continuation weight scaled by f(theta) / f(theta_0),
/// so that at theta_0 it is the renderer's image with the cache's seed, bit for bit. Pixels of
/// other ranks' rows are zero.
capture::Image EstimateImage(const EngineContext& ctx, const Stage1Params& params, const CameraCache& cache,
                             size_t light);

}  // namespace groomlight::stage1
