// Material editing of a fitted bundle (the paper's section 4.4): the global Chiang parameters set
// or scaled, the absorption recoloured everywhere or in a region of the scalp given as a
// grayscale mask over (u, v), and the stage-2 residual kept, scaled or dropped where the edit
// applies. Works on the parameters in memory; the CLI writes the result as a new bundle.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/image_io.h"
#include "core/stage1/stage1_params.h"
#include "core/stage2/residual_model.h"

namespace groomlight::apply {

struct ParameterEdit {
    std::string name;  ///< beta_m, beta_n, alpha, eta
    bool scale = false;  ///< multiply (true) or set (false)
    double value = 0;
};
/// "beta_m=0.25" (set) or, with `scale`, "beta_n=1.2"; INVALID_ARGUMENT naming the text.
StatusOr<ParameterEdit> ParseParameterEdit(const std::string& text, bool scale);

struct MaterialEdit {
    std::vector<ParameterEdit> parameters;
    std::optional<Vec3d> sigma_a;  ///< recolour to this absorption (from melanin or a reflectance)
    /// The region (weights in [0,1]; x = u, y = v, row 0 at v = 0); none: everywhere.
    std::optional<capture::Image> scalp_mask;
    /// The residual where the edit applies (weighted by the mask): x residual_scale (1 keeps it, 0 drops it).
    double residual_scale = 1;
};

struct EditReport {
    size_t texels_changed = 0;  ///< absorption texels whose value changed
    size_t residual_strands_scaled = 0;  ///< carrying strands whose coefficients changed
};

/// Scales each carrying strand j's coefficients by 1 - w_j + w_j x scale (w_j in [0, 1], one per
/// carrying strand: how much of it the edit covers); returns how many changed.
size_t ScaleResidualStrands(stage2::ResidualModel& residual, const std::vector<double>& weight, double scale);

/// Mask weight of each (u, v) column of the absorption volume: the mean over its footprint.
std::vector<double> MaskWeights(const capture::Image& mask, const stage1::VolumeSize& size);

/// Applies `edit`. `residual_root_uv`: (u, v) of each carrying strand's root (needed when the
/// residual is scaled under a mask). Every parameter is checked before anything changes.
StatusOr<EditReport> ApplyMaterialEdit(const MaterialEdit& edit, stage1::Stage1Params& params,
                                       stage2::ResidualModel* residual, const std::vector<Vec2f>& residual_root_uv);

/// The scalp-space absorption for painting a mask: exp(-sigma_a) (the transmittance across one
/// fibre radius, darker where the hair is darker) averaged over the layers, `scale` pixels a
/// texel, row 0 at v = 0.
capture::Image ScalpAbsorptionImage(const stage1::Stage1Params& params, int scale);

}  // namespace groomlight::apply
