// A fitted asset bundle on its capture's groom, ready to render any frame of the capture the way
// the fit models it: stage 1's path-traced BSDF (volumes looked up by the groom's scalp map,
// per-strand edits laid over them), its light gains, and the stage-2 residual on top; or the
// residual alone for a bundle fitted as the GaussianHair-like baseline.
#pragma once

#include <filesystem>
#include <optional>
#include <vector>

#include "core/apply/groom_transfer.h"
#include "core/scene/capture_scene.h"
#include "core/base/status.h"
#include "core/bundle/asset_bundle.h"
#include "core/capture/image_io.h"
#include "core/stage1/stage1_params.h"
#include "core/render/path_tracer.h"
#include "core/stage2/residual_model.h"

namespace groomlight::evaluation {

struct FittedBundle {
    stage1::Stage1Params stage1;
    render::HairMaterial material;
    std::optional<stage2::ResidualModel> residual;
    bool residual_only = false;  ///< no BSDF: the image is the residual (GaussianHair-like)
    size_t parameters = 0;  ///< fitted numbers: stage 1's (unless residual_only) plus the residual's
    int bounces = 4;  ///< the walk's depth the bundle was fitted with
};

/// The bundle's material on the capture's groom (scalp-map lookup plus its strand edits).
StatusOr<render::HairMaterial> BundleMaterial(const bundle::AssetBundle& bundle, const scene::CaptureGroom& groom);

/// Stage 1's fitted numbers: the globals, the absorption volume, the correctives when they have
/// more than one texel, and (with `gains`) a gain per training light.
size_t Stage1ParameterCount(const stage1::Stage1Params& params, const capture::Capture& capture, bool gains = true);

/// The bundle in `dir` on the capture's groom; the residual is left out when `with_residual` is false.
StatusOr<FittedBundle> LoadFittedBundle(const std::filesystem::path& bundle, const scene::CaptureGroom& groom,
                                        bool with_residual = true);

/// The bundle's images of `frames` (all of one camera; indices into the capture's frames), at
/// each frame's light scaled by the fitted gain and at its exposure. Linear RGBA.
StatusOr<std::vector<capture::Image>> RenderBundleFrames(const FittedBundle& bundle, const scene::CaptureGroom& groom,
                                                         const std::vector<size_t>& frames,
                                                         const render::RenderSettings& settings,
                                                         render::RenderStats* stats = nullptr);

}  // namespace groomlight::evaluation
