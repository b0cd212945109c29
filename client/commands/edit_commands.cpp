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
#include "core/stage1/appearance_assets.h"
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
};

int RunEdit(const EditArgs& a) {
    auto s1 = stage1::ReadStage1Assets(a.assets);
    if (!s1.ok()) return ReportError(s1.status());
    if (!a.export_png.empty()) {
        Status w = capture::WritePng(a.export_png, apply::ScalpAbsorptionImage(s1->params, a.png_scale));
        if (!w.ok()) return ReportError(w);
        std::cout << "wrote " << a.export_png << ": exp(-sigma_a) over the scalp (x = u, y = v), " << s1->params.sigma_size().width << " x "
                  << s1->params.sigma_size().height << " texels of " << a.png_scale << " pixels; paint white where an edit applies and "
                  << "give it to --mask\n";
        return 0;
    }
    if (a.out.empty()) return ReportError(absl::InvalidArgumentError("edit: give -o OUT (a new bundle) or --export-scalp-png FILE"));
    std::error_code ec;
    if (fs::exists(a.out) && fs::equivalent(a.out, a.assets, ec))
        return ReportError(absl::InvalidArgumentError("edit: -o must be a new bundle: the original is never modified"));
    std::optional<stage2::ResidualModel> residual;
    if (auto r = stage2::ReadStage2Assets(a.assets); r.ok()) residual = std::move(r->model);
    else if (!absl::IsNotFound(r.status())) return ReportError(r.status());

    // Everything parsed and checked before anything is written.
    apply::MaterialEdit params_edit, colour_edit;
    for (const std::string& t : a.sets) {
        auto e = apply::ParseParameterEdit(t, false);
        if (!e.ok()) return ReportError(absl::InvalidArgumentError(StrCat("--set ", e.status().message())));
        params_edit.parameters.push_back(*e);
    }
    for (const std::string& t : a.scales) {
        auto e = apply::ParseParameterEdit(t, true);
        if (!e.ok()) return ReportError(absl::InvalidArgumentError(StrCat("--scale ", e.status().message())));
        params_edit.parameters.push_back(*e);
    }
    stage1::Stage1Params params = s1->params;
    auto applied = apply::ApplyMaterialEdit(params_edit, params, nullptr, {});
    if (!applied.ok()) return ReportError(applied.status());
    if (!a.melanin.empty()) {
        auto sa = bsdf::SigmaAFromConcentration(std::max(0.0, a.melanin[0]), std::max(0.0, a.melanin[1]));
        colour_edit.sigma_a = Vec3d(sa.x, sa.y, sa.z);
    }
    if (!a.rgb.empty()) {
        for (double c : a.rgb) if (!(c > 0 && c <= 1)) return ReportError(absl::InvalidArgumentError("--rgb: each value must be in (0, 1]"));
        auto sa = bsdf::SigmaAFromReflectance(bsdf::Rgb<double>(a.rgb[0], a.rgb[1], a.rgb[2]), params.beta_n());
        colour_edit.sigma_a = Vec3d(sa.x, sa.y, sa.z);
    }
    if (!a.mask.empty()) {
        auto m = capture::ReadMask(a.mask);
        if (!m.ok()) return ReportError(m.status());
        colour_edit.scalp_mask = std::move(*m);
    }
    if (a.residual == "keep") colour_edit.residual_scale = 1;
    else if (a.residual == "drop") colour_edit.residual_scale = 0;
    else {
        try { colour_edit.residual_scale = std::stod(a.residual); } catch (const std::exception&) {
            return ReportError(absl::InvalidArgumentError(StrCat("--residual: '", a.residual, "' is not keep, drop or a scale factor")));
        }
    }
    // A strand selection: its new absorption is kept per strand (the volume is left as it is),
    // and the residual is scaled on the selected carrying strands.
    const bool by_strands = !a.strand_ids.empty() || !a.box.empty();
    std::optional<apply::StrandAbsorption> strand_edits;
    if (auto existing = apply::ReadStrandAbsorption(a.assets); !existing.ok()) return ReportError(existing.status());
    else strand_edits = std::move(*existing);
    size_t residual_selected = 0;
    if (by_strands) {
        if (!colour_edit.sigma_a) return ReportError(absl::InvalidArgumentError("--strand-ids/--box recolour: give --melanin or --rgb"));
        if (colour_edit.scalp_mask) return ReportError(absl::InvalidArgumentError("give --mask or a strand selection, not both"));
        if (a.capture.empty()) return ReportError(absl::InvalidArgumentError("--strand-ids/--box need --capture (the groom the ids and the box refer to)"));
        auto groom = scene::LoadCaptureGroom(a.capture);
        if (!groom.ok()) return ReportError(groom.status());
        const geometry::StrandSet& strands = groom->scene.strands;
        std::vector<uint32_t> ids;
        if (!a.strand_ids.empty()) {
            auto parsed = apply::ParseStrandIds(a.strand_ids, strands.num_strands());
            if (!parsed.ok()) return ReportError(absl::InvalidArgumentError(StrCat("--strand-ids: ", parsed.status().message())));
            ids = *parsed;
        }
        if (!a.box.empty()) {
            std::vector<uint32_t> in_box = apply::StrandsRootedIn(strands, Vec3d(a.box[0], a.box[1], a.box[2]), Vec3d(a.box[3], a.box[4], a.box[5]));
            ids.insert(ids.end(), in_box.begin(), in_box.end());
            std::sort(ids.begin(), ids.end());
            ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
        }
        if (ids.empty()) return ReportError(absl::InvalidArgumentError("the strand selection is empty (no ids, or no root in --box)"));
        if (!strand_edits) strand_edits = apply::StrandAbsorption{strands.num_strands(), {}};
        if (strand_edits->strands != strands.num_strands())
            return ReportError(absl::InvalidArgumentError(StrCat("the bundle's strand edits are for ", strand_edits->strands, " strands; the capture has ", strands.num_strands())));
        for (uint32_t id : ids) strand_edits->sigma_a[id] = *colour_edit.sigma_a;
        if (residual && colour_edit.residual_scale != 1) {
            std::vector<uint32_t> carriers = apply::ResidualCarriers(strands, groom->capture.hair.radius, residual->config());
            std::vector<double> selected(carriers.size(), 0.0);
            for (size_t j = 0; j < carriers.size(); ++j) selected[j] = std::binary_search(ids.begin(), ids.end(), carriers[j]) ? 1.0 : 0.0;
            residual_selected = apply::ScaleResidualStrands(*residual, selected, colour_edit.residual_scale);
        }
        colour_edit.sigma_a.reset();
        colour_edit.residual_scale = 1;  // done above, for the selection alone
        std::cout << ids.size() << " strands selected (" << residual_selected << " of them carry the residual)\n";
    }
    bool whole_residual_dropped = residual && colour_edit.residual_scale == 0 && !colour_edit.scalp_mask;
    std::vector<Vec2f> root_uv;
    if (residual && colour_edit.scalp_mask && colour_edit.residual_scale != 1) {
        // The carrying strands' roots on the scalp, from the capture the bundle was fitted on.
        if (a.capture.empty()) return ReportError(absl::InvalidArgumentError("--residual with --mask needs --capture (to place the residual's strands on the scalp)"));
        auto groom = scene::LoadCaptureGroom(a.capture);
        if (!groom.ok()) return ReportError(groom.status());
        const geometry::StrandSet& strands = groom->scene.strands;
        root_uv = groom->map.MapRoots(apply::StrandRoots(strands, apply::ResidualCarriers(strands, groom->capture.hair.radius, residual->config())));
    }
    auto report = apply::ApplyMaterialEdit(colour_edit, params, whole_residual_dropped ? nullptr : (residual ? &*residual : nullptr), root_uv);
    if (!report.ok()) return ReportError(report.status());

    // The new bundle: the original's record, the edited stage 1, the residual as the flag says.
    fs::create_directories(a.out, ec);
    if (ec) return ReportError(absl::PermissionDeniedError(StrCat("cannot create '", a.out, "': ", ec.message())));
    fs::copy_file(fs::path(a.assets) / "appearance.json", fs::path(a.out) / "appearance.json", fs::copy_options::overwrite_existing, ec);
    if (ec) return ReportError(absl::PermissionDeniedError(StrCat("cannot write '", a.out, "/appearance.json': ", ec.message())));
    json record = {{"from", fs::absolute(a.assets).string()}, {"set", a.sets}, {"scale", a.scales}, {"residual", a.residual},
                   {"mask", a.mask}, {"texels_recoloured", report->texels_changed}, {"residual_strands_scaled", report->residual_strands_scaled + residual_selected},
                   {"strand_ids", a.strand_ids}, {"box", a.box}};
    if (colour_edit.sigma_a) record["sigma_a"] = {colour_edit.sigma_a->x, colour_edit.sigma_a->y, colour_edit.sigma_a->z};
    Status w = stage1::WriteStage1Assets(a.out, params, s1->light_ids, json{{"edit", record}}.dump());
    if (!w.ok()) return ReportError(w);
    fs::remove(fs::path(a.out) / apply::kStrandAbsorptionFile, ec);
    if (strand_edits) {
        w = apply::WriteStrandAbsorption(a.out, *strand_edits);
        if (!w.ok()) return ReportError(w);
    }
    fs::remove(fs::path(a.out) / "residual.bin", ec);
    if (residual && !whole_residual_dropped) {
        w = stage2::WriteResidual(fs::path(a.out) / "residual.bin", *residual);
        if (!w.ok()) return ReportError(w);
    } else if (whole_residual_dropped) {
        auto bytes = ReadFileBytes(fs::path(a.out) / "appearance.json");
        if (!bytes.ok()) return ReportError(bytes.status());
        json doc = json::parse(bytes->begin(), bytes->end(), nullptr, false);
        doc["residual"] = {{"dropped", true}, {"reason", "dropped by groomlight edit --residual drop"}};
        std::string text = doc.dump(2);
        w = WriteFileBytesAtomically(fs::path(a.out) / "appearance.json", text.data(), text.size());
        if (!w.ok()) return ReportError(w);
    }
    std::cout << "wrote " << a.out << ": beta_m " << params.beta_m() << ", beta_n " << params.beta_n() << ", alpha " << params.alpha_degrees()
              << ", eta " << params.eta() << "; " << report->texels_changed << " absorption texels recoloured; residual "
              << (!residual ? "none" : whole_residual_dropped ? "dropped" : StrCat(report->residual_strands_scaled + residual_selected, " carrying strands scaled"))
              << "\n";
    return 0;
}

}  // namespace

void AddEditCommands(CLI::App& app, Runner& run) {
    auto a = std::make_shared<EditArgs>();
    CLI::App* e = app.add_subcommand(
        "edit", "Edit a fitted appearance into a new bundle (the original is never modified): set or scale beta_m, beta_n, alpha, "
                "eta; recolour by melanin or a reflectance, everywhere or in a scalp region painted on --export-scalp-png's image; "
                "keep, scale or drop the stage-2 residual where the edit applies");
    e->add_option("--assets", a->assets, "Fitted asset bundle to edit")->required();
    e->add_option("-o,--out", a->out, "The new bundle");
    e->add_option("--set", a->sets, "NAME=VALUE for beta_m, beta_n, alpha (degrees) or eta; repeatable");
    e->add_option("--scale", a->scales, "NAME=FACTOR, multiplying beta_m, beta_n, alpha or eta; repeatable");
    auto* colour = e->add_option_group("colour", "recolour (one of)");
    colour->add_option("--melanin", a->melanin, "Eumelanin and pheomelanin concentrations")->expected(2);
    colour->add_option("--rgb", a->rgb, "Target reflectance RGB in (0, 1]")->expected(3);
    colour->require_option(0, 1);
    e->add_option("--strand-ids", a->strand_ids, "The region as strands of the capture's groom: ids and ranges, e.g. 3,7,10-20 (needs --capture)");
    e->add_option("--box", a->box, "The region as the strands rooted in a world-space box X0 Y0 Z0 X1 Y1 Z1, metres (needs --capture)")->expected(6);
    e->add_option("--mask", a->mask, "Grayscale PNG over the scalp (x = u, y = v, as --export-scalp-png writes it): the region edited");
    e->add_option("--residual", a->residual, "The residual where the edit applies: keep, drop, or a scale factor")->capture_default_str();
    e->add_option("--capture", a->capture, "The capture the bundle was fitted on (needed for --residual with --mask)");
    e->add_option("--export-scalp-png", a->export_png, "Write the scalp-space absorption as a PNG to paint a mask on, and stop");
    e->add_option("--png-scale", a->png_scale, "Pixels per texel in --export-scalp-png")->check(CLI::Range(1, 256))->capture_default_str();
    e->callback([a, &run] { run = [a] { return RunEdit(*a); }; });
}

}  // namespace groomlight::cli
