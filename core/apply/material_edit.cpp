#include "core/apply/material_edit.h"

#include <algorithm>
#include <cmath>

#include "core/base/strings.h"

namespace groomlight::apply {

StatusOr<ParameterEdit> ParseParameterEdit(const std::string& text, bool scale) {
    ParameterEdit e;
    e.scale = scale;
    size_t eq = text.find('=');
    if (eq == std::string::npos)
        return absl::InvalidArgumentError(StrCat("'", text, "': expected NAME=VALUE (beta_m, beta_n, alpha or eta)"));
    e.name = text.substr(0, eq);
    if (e.name != "beta_m" && e.name != "beta_n" && e.name != "alpha" && e.name != "eta")
        return absl::InvalidArgumentError(
            StrCat("'", text, "': unknown parameter '", e.name, "' (beta_m, beta_n, alpha or eta)"));
    try {
        size_t used = 0;
        e.value = std::stod(text.substr(eq + 1), &used);
        if (used != text.size() - eq - 1) throw std::invalid_argument("trailing characters");
    } catch (const std::exception&) {
        return absl::InvalidArgumentError(StrCat("'", text, "': the value is not a number"));
    }
    if (!std::isfinite(e.value)) return absl::InvalidArgumentError(StrCat("'", text, "': the value is not finite"));
    return e;
}

std::vector<double> MaskWeights(const capture::Image& mask, const stage1::VolumeSize& size) {
    std::vector<double> w(size_t(size.width) * size_t(size.height), 0.0);
    for (int v = 0; v < size.height; ++v)
        for (int u = 0; u < size.width; ++u) {
            // Pixels whose centres fall in the texel's cell; the nearest pixel when none does.
            int x0 = int(std::floor(double(u) * mask.width / size.width)),
                x1 = int(std::ceil(double(u + 1) * mask.width / size.width));
            int y0 = int(std::floor(double(v) * mask.height / size.height)),
                y1 = int(std::ceil(double(v + 1) * mask.height / size.height));
            x1 = std::max(x1, x0 + 1);
            y1 = std::max(y1, y0 + 1);
            double sum = 0;
            int n = 0;
            for (int y = y0; y < std::min(y1, mask.height); ++y)
                for (int x = x0; x < std::min(x1, mask.width); ++x, ++n)
                    sum += std::clamp(double(mask.at(x, y, 0)), 0.0, 1.0);
            w[size_t(v) * size_t(size.width) + size_t(u)] = n ? sum / n : 0.0;
        }
    return w;
}

StatusOr<EditReport> ApplyMaterialEdit(const MaterialEdit& edit, stage1::Stage1Params& params,
                                       stage2::ResidualModel* residual, const std::vector<Vec2f>& residual_root_uv) {
    using P = stage1::Stage1Params;
    double g[4] = {params.beta_m(), params.beta_n(), params.alpha_degrees(), params.eta()};
    for (const ParameterEdit& e : edit.parameters) {
        int i = e.name == "beta_m" ? 0 : e.name == "beta_n" ? 1 : e.name == "alpha" ? 2 : e.name == "eta" ? 3 : -1;
        if (i < 0) return absl::InvalidArgumentError(StrCat("edit: unknown parameter '", e.name, "'"));
        g[i] = e.scale ? g[i] * e.value : e.value;
    }
    if (!(g[0] > P::kBetaMin && g[0] < P::kBetaMax))
        return absl::InvalidArgumentError(
            StrCat("edit: beta_m ", g[0], " outside (", P::kBetaMin, ", ", P::kBetaMax, ")"));
    if (!(g[1] > P::kBetaMin && g[1] < P::kBetaMax))
        return absl::InvalidArgumentError(
            StrCat("edit: beta_n ", g[1], " outside (", P::kBetaMin, ", ", P::kBetaMax, ")"));
    if (!(std::abs(g[2]) < P::kAlphaMax))
        return absl::InvalidArgumentError(
            StrCat("edit: alpha ", g[2], " degrees outside (-", P::kAlphaMax, ", ", P::kAlphaMax, ")"));
    if (!(g[3] > P::kEtaMin && g[3] < P::kEtaMax))
        return absl::InvalidArgumentError(StrCat("edit: eta ", g[3], " outside (", P::kEtaMin, ", ", P::kEtaMax, ")"));
    if (edit.sigma_a)
        for (int c = 0; c < 3; ++c)
            if (!((*edit.sigma_a)[size_t(c)] > 0) || !std::isfinite((*edit.sigma_a)[size_t(c)]))
                return absl::InvalidArgumentError("edit: the new absorption must be positive and finite");
    if (!(edit.residual_scale >= 0) || !std::isfinite(edit.residual_scale))
        return absl::InvalidArgumentError("edit: the residual scale must be >= 0");
    if (edit.scalp_mask && (edit.scalp_mask->width < 1 || edit.scalp_mask->height < 1))
        return absl::InvalidArgumentError("edit: empty mask");
    if (residual && edit.scalp_mask && edit.residual_scale != 1 && residual_root_uv.size() != residual->num_strands())
        return absl::InvalidArgumentError(
            "edit: scaling the residual in a region needs every carrying strand's root (u, v)");

    EditReport report;
    if (edit.parameters.size()) params.SetGlobals(g[0], g[1], g[2], g[3]);
    const stage1::VolumeSize& s = params.sigma_size();
    std::vector<double> weight =
        edit.scalp_mask ? MaskWeights(*edit.scalp_mask, s) : std::vector<double>(size_t(s.width) * s.height, 1.0);
    if (edit.sigma_a) {
        // Blended in log absorption by the region's weight: a soft mask edge is a soft colour edge.
        for (int w = 0; w < s.layers; ++w)
            for (size_t uv = 0; uv < weight.size(); ++uv) {
                if (weight[uv] <= 0) continue;
                size_t t = size_t(w) * weight.size() + uv;
                for (int c = 0; c < 3; ++c) {
                    double& raw = params.raw()[params.sigma_offset() + 3 * t + size_t(c)];
                    raw = (1 - weight[uv]) * raw + weight[uv] * std::log((*edit.sigma_a)[size_t(c)]);
                }
                ++report.texels_changed;
            }
    }
    if (residual && edit.residual_scale != 1) {
        std::vector<double> strand_weight(residual->num_strands(), 1.0);
        if (edit.scalp_mask)
            for (size_t j = 0; j < strand_weight.size(); ++j) {
                // The strand's weight: the mask at its root's (u, v) column.
                int u = std::clamp(int(residual_root_uv[j].x * float(s.width)), 0, s.width - 1);
                int v = std::clamp(int(residual_root_uv[j].y * float(s.height)), 0, s.height - 1);
                strand_weight[j] = weight[size_t(v) * size_t(s.width) + size_t(u)];
            }
        report.residual_strands_scaled = ScaleResidualStrands(*residual, strand_weight, edit.residual_scale);
    }
    return report;
}

size_t ScaleResidualStrands(stage2::ResidualModel& residual, const std::vector<double>& weight, double scale) {
    const size_t block = residual.config().per_strand();
    size_t changed = 0;
    for (size_t j = 0; j < residual.num_strands() && j < weight.size(); ++j) {
        if (weight[j] <= 0) continue;
        double f = 1 - weight[j] + weight[j] * scale;
        for (size_t q = 0; q < block; ++q) residual.coeffs()[j * block + q] *= f;
        ++changed;
    }
    return changed;
}

capture::Image ScalpAbsorptionImage(const stage1::Stage1Params& params, int scale) {
    const stage1::VolumeSize& s = params.sigma_size();
    scale = std::max(1, scale);
    capture::Image im(s.width * scale, s.height * scale, 3);
    for (int v = 0; v < s.height; ++v)
        for (int u = 0; u < s.width; ++u)
            for (int c = 0; c < 3; ++c) {
                double t = 0;
                for (int w = 0; w < s.layers; ++w)
                    t += std::exp(-params.SigmaTexel(size_t((w * s.height + v) * s.width + u), c));
                for (int y = 0; y < scale; ++y)
                    for (int x = 0; x < scale; ++x) im.at(u * scale + x, v * scale + y, c) = float(t / s.layers);
            }
    return im;
}

}  // namespace groomlight::apply
