// groomlight edit: a new asset bundle with the material edited (the original is never touched),
// or the bundle's scalp-space absorption as a PNG to paint a region mask on.
#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>

#include "client/commands/commands.h"
#include "core/apply/groom_transfer.h"
#include "core/apply/material_edit.h"
#include "core/apply/strand_edits.h"
#include "core/base/binary_reader.h"
#include "core/base/strings.h"
#include "core/bsdf/chiang_hair.h"
#include "core/capture/manifest.h"
#include "core/bundle/asset_bundle.h"
#include "core/stage1/stage1_fit.h"
#include "core/geometry/scalp_map.h"
#include "core/stage2/stage2_fit.h"

namespace groomlight::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct EditArgs {
    std::string assets, out, mask, capture, residual = "keep", export_png, strand_ids;
    std::vector<std::string> sets, scales;
    std::vector<double> melanin, rgb, box;
    int png_scale = 32;
    bool json = false;
};

int ExportScalpPng(const EditArgs& a, const stage1::Stage1Params& params) {
    Status w = capture::WritePng(a.export_png, apply::ScalpAbsorptionImage(params, a.png_scale));
    if (!w.ok()) return ReportError(w);
    if (a.json) {
        PrintJsonLine({{"wrote", a.export_png},
                       {"texels", {params.sigma_size().width, params.sigma_size().height}},
                       {"pixels_per_texel", a.png_scale}});
        return 0;
    }
    std::cout << "wrote " << a.export_png << ": exp(-sigma_a) over the scalp (x = u, y = v), "
              << params.sigma_size().width << " x " << params.sigma_size().height << " texels of " << a.png_scale
              << " pixels; paint white where an edit applies and "
              << "give it to --mask\n";
    return 0;
}

// --set and --scale.
StatusOr<apply::MaterialEdit> ParseParameterEdits(const EditArgs& a) {
    apply::MaterialEdit edit;
    for (const auto& [texts, scale] : {std::pair{&a.sets, false}, std::pair{&a.scales, true}}) {
        for (const std::string& t : *texts) {
            auto e = apply::ParseParameterEdit(t, scale);
            if (!e.ok()) return absl::InvalidArgumentError(StrCat(scale ? "--scale " : "--set ", e.status().message()));
            edit.parameters.push_back(*e);
        }
    }
    return edit;
}

// --melanin or --rgb, --mask and --residual.
StatusOr<apply::MaterialEdit> ParseColourEdit(const EditArgs& a, const stage1::Stage1Params& params) {
    apply::MaterialEdit edit;
    if (!a.melanin.empty()) {
        auto sa = bsdf::SigmaAFromConcentration(std::max(0.0, a.melanin[0]), std::max(0.0, a.melanin[1]));
        edit.sigma_a = Vec3d(sa.x, sa.y, sa.z);
    }
    if (!a.rgb.empty()) {
        for (double c : a.rgb)
            if (!(c > 0 && c <= 1)) return absl::InvalidArgumentError("--rgb: each value must be in (0, 1]");
        auto sa = bsdf::SigmaAFromReflectance(bsdf::Rgb<double>(a.rgb[0], a.rgb[1], a.rgb[2]), params.beta_n());
        edit.sigma_a = Vec3d(sa.x, sa.y, sa.z);
    }
    if (!a.mask.empty()) { GROOMLIGHT_ASSIGN_OR_RETURN(edit.scalp_mask, capture::ReadMask(a.mask)); }
    if (a.residual == "keep") edit.residual_scale = 1;
    else if (a.residual == "drop") edit.residual_scale = 0;
    else {
        try {
            edit.residual_scale = std::stod(a.residual);
        } catch (const std::exception&) {
            return absl::InvalidArgumentError(
                StrCat("--residual: '", a.residual, "' is not keep, drop or a scale factor"));
        }
    }
    return edit;
}

// --strand-ids and --box on the capture's groom, sorted and without repeats.
StatusOr<std::vector<uint32_t>> SelectStrands(const EditArgs& a, const geometry::StrandSet& strands) {
    std::vector<uint32_t> ids;
    if (!a.strand_ids.empty()) {
        auto parsed = apply::ParseStrandIds(a.strand_ids, strands.num_strands());
        if (!parsed.ok()) return absl::InvalidArgumentError(StrCat("--strand-ids: ", parsed.status().message()));
        ids = *parsed;
    }
    if (!a.box.empty()) {
        std::vector<uint32_t> in_box =
            apply::StrandsRootedIn(strands, Vec3d(a.box[0], a.box[1], a.box[2]), Vec3d(a.box[3], a.box[4], a.box[5]));
        ids.insert(ids.end(), in_box.begin(), in_box.end());
        std::sort(ids.begin(), ids.end());
        ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    }
    if (ids.empty()) return absl::InvalidArgumentError("the strand selection is empty (no ids, or no root in --box)");
    return ids;
}

// A strand selection: its new absorption is kept per strand (the volume is left as it is), and
// the residual is scaled on the selected carrying strands. The colour edit is used up. Returns
// the number of carrying strands scaled.
StatusOr<size_t> ApplyStrandSelection(const EditArgs& a, apply::MaterialEdit& colour, bundle::AssetBundle& b) {
    if (!colour.sigma_a) return absl::InvalidArgumentError("--strand-ids/--box recolour: give --melanin or --rgb");
    if (colour.scalp_mask) return absl::InvalidArgumentError("give --mask or a strand selection, not both");
    if (a.capture.empty())
        return absl::InvalidArgumentError("--strand-ids/--box need --capture (the groom the ids and the box refer to)");
    GROOMLIGHT_ASSIGN_OR_RETURN(scene::CaptureGroom groom, scene::LoadCaptureGroom(a.capture));
    const geometry::StrandSet& strands = groom.scene.strands;
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint32_t> ids, SelectStrands(a, strands));
    if (!b.strand_absorption) b.strand_absorption = bundle::StrandAbsorption{strands.num_strands(), {}};
    if (b.strand_absorption->strands != strands.num_strands())
        return absl::InvalidArgumentError(StrCat("the bundle's strand edits are for ", b.strand_absorption->strands,
                                                 " strands; the capture has ", strands.num_strands()));
    for (uint32_t id : ids) b.strand_absorption->sigma_a[id] = *colour.sigma_a;
    size_t scaled = 0;
    stage2::ResidualModel* residual = b.residual && b.residual->model ? &*b.residual->model : nullptr;
    if (residual && colour.residual_scale != 1) {
        std::vector<uint32_t> carriers =
            apply::ResidualCarriers(strands, groom.capture.hair.radius, residual->config());
        std::vector<double> selected(carriers.size(), 0.0);
        for (size_t j = 0; j < carriers.size(); ++j)
            selected[j] = std::binary_search(ids.begin(), ids.end(), carriers[j]) ? 1.0 : 0.0;
        scaled = apply::ScaleResidualStrands(*residual, selected, colour.residual_scale);
    }
    colour.sigma_a.reset();
    colour.residual_scale = 1;  // done here, for the selection alone
    if (!a.json) std::cout << ids.size() << " strands selected (" << scaled << " of them carry the residual)\n";
    return scaled;
}

// The carrying strands' roots on the scalp, from the capture the bundle was fitted on.
StatusOr<std::vector<Vec2f>> ResidualRootsOnScalp(const EditArgs& a, const stage2::ResidualModel& residual) {
    if (a.capture.empty())
        return absl::InvalidArgumentError(
            "--residual with --mask needs --capture (to place the residual's strands on the scalp)");
    GROOMLIGHT_ASSIGN_OR_RETURN(scene::CaptureGroom groom, scene::LoadCaptureGroom(a.capture));
    const geometry::StrandSet& strands = groom.scene.strands;
    return groom.map.MapRoots(
        apply::StrandRoots(strands, apply::ResidualCarriers(strands, groom.capture.hair.radius, residual.config())));
}

int RunEdit(const EditArgs& a) {
    auto read = bundle::ReadBundle(a.assets);
    if (!read.ok()) return ReportError(read.status());
    bundle::AssetBundle b = std::move(*read);
    if (!a.export_png.empty()) return ExportScalpPng(a, b.stage1);
    if (a.out.empty())
        return ReportError(absl::InvalidArgumentError("edit: give -o OUT (a new bundle) or --export-scalp-png FILE"));
    std::error_code ec;
    if (fs::exists(a.out) && fs::equivalent(a.out, a.assets, ec))
        return ReportError(absl::InvalidArgumentError("edit: -o must be a new bundle: the original is never modified"));

    // Everything parsed and checked before anything is written.
    auto params_edit = ParseParameterEdits(a);
    if (!params_edit.ok()) return ReportError(params_edit.status());
    if (auto applied = apply::ApplyMaterialEdit(*params_edit, b.stage1, nullptr, {}); !applied.ok())
        return ReportError(applied.status());
    auto colour_edit = ParseColourEdit(a, b.stage1);
    if (!colour_edit.ok()) return ReportError(colour_edit.status());
    size_t residual_selected = 0;
    if (!a.strand_ids.empty() || !a.box.empty()) {
        auto scaled = ApplyStrandSelection(a, *colour_edit, b);
        if (!scaled.ok()) return ReportError(scaled.status());
        residual_selected = *scaled;
    }
    stage2::ResidualModel* residual = b.residual && b.residual->model ? &*b.residual->model : nullptr;
    const bool whole_residual_dropped = residual && colour_edit->residual_scale == 0 && !colour_edit->scalp_mask;
    std::vector<Vec2f> root_uv;
    if (residual && colour_edit->scalp_mask && colour_edit->residual_scale != 1) {
        auto roots = ResidualRootsOnScalp(a, *residual);
        if (!roots.ok()) return ReportError(roots.status());
        root_uv = std::move(*roots);
    }
    auto report =
        apply::ApplyMaterialEdit(*colour_edit, b.stage1, whole_residual_dropped ? nullptr : residual, root_uv);
    if (!report.ok()) return ReportError(report.status());

    // The new bundle: the original's record, the edited stage 1, the residual as the flag says.
    json record = {{"from", fs::absolute(a.assets).string()},
                   {"set", a.sets},
                   {"scale", a.scales},
                   {"residual", a.residual},
                   {"mask", a.mask},
                   {"texels_recoloured", report->texels_changed},
                   {"residual_strands_scaled", report->residual_strands_scaled + residual_selected},
                   {"strand_ids", a.strand_ids},
                   {"box", a.box}};
    if (colour_edit->sigma_a)
        record["sigma_a"] = {colour_edit->sigma_a->x, colour_edit->sigma_a->y, colour_edit->sigma_a->z};
    if (whole_residual_dropped)
        b.residual =
            bundle::Residual{std::nullopt, false, R"({"reason": "dropped by groomlight edit --residual drop"})"};
    Status w = b.Merge(json{{"edit", record}}.dump());
    if (w.ok()) w = bundle::WriteBundle(a.out, b);
    if (!w.ok()) return ReportError(w);
    const stage1::Stage1Params& params = b.stage1;
    const std::string residual_state = !residual ? "none"
        : whole_residual_dropped
        ? "dropped"
        : StrCat(report->residual_strands_scaled + residual_selected, " carrying strands scaled");
    if (a.json) {
        PrintJsonLine({{"wrote", a.out},
                       {"beta_m", params.beta_m()},
                       {"beta_n", params.beta_n()},
                       {"alpha_degrees", params.alpha_degrees()},
                       {"eta", params.eta()},
                       {"residual", residual_state},
                       {"edit", record}});
        return 0;
    }
    std::cout << "wrote " << a.out << ": beta_m " << params.beta_m() << ", beta_n " << params.beta_n() << ", alpha "
              << params.alpha_degrees() << ", eta " << params.eta() << "; " << report->texels_changed
              << " absorption texels recoloured; residual " << residual_state << "\n";
    return 0;
}

}  // namespace

void AddEditCommands(CLI::App& app, Runner& run) {
    auto a = std::make_shared<EditArgs>();
    CLI::App* e = app.add_subcommand("edit",
                                     "Edit a fitted appearance into a new bundle (the original is never modified): set "
                                     "or scale beta_m, beta_n, alpha, "
                                     "eta; recolour by melanin or a reflectance, everywhere or in a scalp region "
                                     "painted on --export-scalp-png's image; "
                                     "keep, scale or drop the stage-2 residual where the edit applies");
    e->add_option("--assets", a->assets, "Fitted asset bundle to edit")->required();
    e->add_option("-o,--out", a->out, "The new bundle");
    e->add_option("--set", a->sets, "NAME=VALUE for beta_m, beta_n, alpha (degrees) or eta; repeatable");
    e->add_option("--scale", a->scales, "NAME=FACTOR, multiplying beta_m, beta_n, alpha or eta; repeatable");
    auto* colour = e->add_option_group("colour", "recolour (one of)");
    colour->add_option("--melanin", a->melanin, "Eumelanin and pheomelanin concentrations")->expected(2);
    colour->add_option("--rgb", a->rgb, "Target reflectance RGB in (0, 1]")->expected(3);
    colour->require_option(0, 1);
    e->add_option("--strand-ids", a->strand_ids,
                  "The region as strands of the capture's groom: ids and ranges, e.g. 3,7,10-20 (needs --capture)");
    e->add_option("--box", a->box,
                  "The region as the strands rooted in a world-space box X0 Y0 Z0 X1 Y1 Z1, metres (needs --capture)")
        ->expected(6);
    e->add_option("--mask", a->mask,
                  "Grayscale PNG over the scalp (x = u, y = v, as --export-scalp-png writes it): the region edited");
    e->add_option("--residual", a->residual, "The residual where the edit applies: keep, drop, or a scale factor")
        ->capture_default_str();
    e->add_option("--capture", a->capture, "The capture the bundle was fitted on (needed for --residual with --mask)");
    e->add_flag("--json", a->json, "Print one JSON line (what was written, the edited values) instead of text");
    e->add_option("--export-scalp-png", a->export_png,
                  "Write the scalp-space absorption as a PNG to paint a mask on, and stop");
    e->add_option("--png-scale", a->png_scale, "Pixels per texel in --export-scalp-png")
        ->check(CLI::Range(1, 256))
        ->capture_default_str();
    e->callback([a, &run] { run = [a] { return RunEdit(*a); }; });
}

}  // namespace groomlight::cli
