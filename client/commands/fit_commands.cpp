// groomlight fit --local: fit stage 1 on this machine (the service runs the same core).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "client/commands/commands.h"
#include "core/base/strings.h"
#include "core/capture/manifest.h"
#include "core/fit/appearance_assets.h"
#include "core/fit/stage1_fit.h"
#include "core/stage2/stage2_fit.h"

namespace groomlight::cli {
namespace {

using nlohmann::json;

struct FitArgs {
    std::string capture, out, config, variant = "full", checkpoint, stage = "both";
    std::optional<int> iterations;
    bool resume = false, quiet = false;
};

// The "stage2" object of a fit configuration.
Status ApplyStage2Config(const std::string& path, const json& j, stage2::Stage2Options& o) {
    if (!j.is_object()) return absl::InvalidArgumentError(StrCat("--config '", path, "': /stage2 must be an object"));
    for (auto it = j.begin(); it != j.end(); ++it) {
        const std::string& k = it.key();
        const json& v = *it;
        try {
            if (k == "select") o.select = v;
            else if (k == "view_degrees") o.view_degrees = v.get<std::vector<int>>();
            else if (k == "light_degrees") o.light_degrees = v.get<std::vector<int>>();
            else if (k == "anchor_counts") o.anchor_counts = v.get<std::vector<int>>();
            else if (k == "strand_fractions") o.strand_fractions = v.get<std::vector<double>>();
            else if (k == "view_degree") o.model.view_degree = v;
            else if (k == "light_degree") o.model.light_degree = v;
            else if (k == "anchors") o.model.anchors = v;
            else if (k == "strand_fraction") o.model.strand_fraction = v;
            else if (k == "segments") o.model.segments = v;
            else if (k == "tolerance_db") o.tolerance_db = v;
            else if (k == "ridge") o.ridge = v;
            else if (k == "solver") {
                std::string name = v;
                if (name != "cgls" && name != "adam") return absl::InvalidArgumentError(StrCat("--config '", path, "': /stage2/solver must be \"cgls\" or \"adam\""));
                o.solver = name == "cgls" ? stage2::Solver::kCgls : stage2::Solver::kAdam;
            }
            else if (k == "max_iterations") o.max_iterations = v;
            else if (k == "patience") o.patience = v;
            else if (k == "validation_light_every") o.validation_light_every = v;
            else if (k == "target_spp") o.target_spp = v;
            else if (k == "eval_spp") o.eval_spp = v;
            else if (k == "seed") o.seed = v;
            else return absl::InvalidArgumentError(StrCat("--config '", path, "': unknown key /stage2/", k));
        } catch (const json::exception& e) {
            return absl::InvalidArgumentError(StrCat("--config '", path, "': /stage2/", k, ": ", e.what()));
        }
    }
    if (o.max_iterations < 1 || o.target_spp < 1 || o.eval_spp < 1 || o.model.segments < 1)
        return absl::InvalidArgumentError(StrCat("--config '", path, "': /stage2: max_iterations, target_spp, eval_spp and segments must be >= 1"));
    return Status();
}

// Fit configuration file: every key optional, unknown keys are errors naming them; stage-2
// settings live under "stage2".
Status ApplyFitConfig(const std::string& path, fit::Stage1Options& o, stage2::Stage2Options& o2) {
    std::ifstream in(path);
    if (!in) return absl::NotFoundError(StrCat("--config '", path, "': cannot read"));
    json j = json::parse(in, nullptr, false);
    if (j.is_discarded() || !j.is_object()) return absl::InvalidArgumentError(StrCat("--config '", path, "': not a JSON object"));
    auto volume = [](const json& v, fit::VolumeSize& s) {
        s.layers = v.at(0);
        s.height = v.at(1);
        s.width = v.at(2);
    };
    for (auto it = j.begin(); it != j.end(); ++it) {
        const std::string& k = it.key();
        const json& v = *it;
        try {
            if (k == "stage2") {
                GROOMLIGHT_RETURN_IF_ERROR(ApplyStage2Config(path, v, o2));
                continue;
            }
            if (k == "iterations") o.iterations = v;
            else if (k == "batch") o.batch = v;
            else if (k == "batch_cameras") o.batch_cameras = v;
            else if (k == "average_from") o.average_from = v;
            else if (k == "loss") {
                std::string l = v;
                if (l != "l1" && l != "l2") return absl::InvalidArgumentError(StrCat("--config '", path, "': /loss must be \"l1\" or \"l2\""));
                o.loss = l == "l1" ? fit::LossKind::kL1 : fit::LossKind::kL2;
            }
            else if (k == "sigma_volume") volume(v, o.sigma_volume);
            else if (k == "rotation_volume") volume(v, o.rotation_volume);
            else if (k == "max_rotation_degrees") o.max_rotation_degrees = v;
            else if (k == "lr_globals") o.lr_globals = v;
            else if (k == "lr_sigma") o.lr_sigma = v;
            else if (k == "lr_rotation") o.lr_rotation = v;
            else if (k == "lr_gains") o.lr_gains = v;
            else if (k == "final_lr_fraction") o.final_lr_fraction = v;
            else if (k == "smooth_sigma") o.smooth_sigma = v;
            else if (k == "smooth_rotation") o.smooth_rotation = v;
            else if (k == "cache_spp") o.cache_spp = v;
            else if (k == "refresh_every") o.refresh_every = v;
            else if (k == "refresh_spread") o.refresh_spread = v;
            else if (k == "retrace_every_iteration") o.retrace_every_iteration = v;
            else if (k == "validate_every") o.validate_every = v;
            else if (k == "patience") o.patience = v;
            else if (k == "checkpoint_every") o.checkpoint_every = v;
            else if (k == "seed") o.seed = v;
            else if (k == "bounces") o.bounces = v;
            else if (k == "rr_depth") o.rr_depth = v;
            else return absl::InvalidArgumentError(StrCat("--config '", path, "': unknown key /", k));
        } catch (const json::exception& e) {
            return absl::InvalidArgumentError(StrCat("--config '", path, "': /", k, ": ", e.what()));
        }
    }
    if (o.iterations < 1 || o.batch < 1 || o.cache_spp < 1 || o.bounces < 1)
        return absl::InvalidArgumentError(StrCat("--config '", path, "': iterations, batch, cache_spp and bounces must be >= 1"));
    return Status();
}

// A redrawn bar on a terminal; one line per tenth of the work in a log file.
void DrawBar(bool tty, const std::string& label, int step, int total, const std::string& detail, double elapsed_s, double eta_s) {
    if (total <= 0) return;
    int bar = 30 * std::clamp(step, 0, total) / total;
    std::cerr << (tty ? "\r" : "") << label << " [" << std::string(size_t(bar), '#') << std::string(size_t(30 - bar), ' ') << "] "
              << step << "/" << total << " " << detail << ", " << int(elapsed_s) << " s, ETA " << int(eta_s) << " s   "
              << (tty ? "" : "\n") << std::flush;
}

std::string Db(double v) { return StrCat(std::round(v * 100) / 100, " dB"); }

int RunStage1(const FitArgs& a, const capture::Capture& cap, fit::Stage1Options o) {
    auto variant = fit::ParseVariant(a.variant);
    if (!variant.ok()) return ReportError(variant.status());
    o.variant = *variant;
    if (a.iterations) o.iterations = *a.iterations;
    o.checkpoint = a.checkpoint.empty() ? std::filesystem::path(a.out) / "stage1.ckpt" : std::filesystem::path(a.checkpoint);
    if (o.checkpoint_every == 0) o.checkpoint_every = 25;
    fit::Stage1Control control;
    control.resume = a.resume;
    if (!a.quiet) {
        bool tty = isatty(STDERR_FILENO) != 0;
        control.progress = [tty](const fit::Stage1Progress& p) {
            if (!tty && p.iteration != p.total && (p.iteration * 10) / p.total == ((p.iteration - 1) * 10) / p.total) return;
            std::string detail = StrCat("loss ", p.loss);
            if (p.heldout_psnr_db != 0) detail += StrCat(" held-out ", Db(p.heldout_psnr_db));
            DrawBar(tty, "stage 1", p.iteration, p.total, detail, p.elapsed_s, p.eta_s);
        };
    }
    auto result = fit::FitStage1(cap, o, control);
    if (!a.quiet) std::cerr << "\n";
    if (!result.ok()) return ReportError(result.status());
    std::vector<std::string> ids;
    for (const auto& l : cap.lights) ids.push_back(l.id);
    json extra = {{"provenance", {{"capture", std::filesystem::absolute(a.capture).string()},
                                  {"variant", a.variant},
                                  {"iterations", result->iterations_run},
                                  {"generator", "groomlight fit --local"}}},
                  {"metrics", {{"stage1_heldout_psnr_db", result->heldout_psnr_db},
                               {"stage1_final_loss", result->final_loss},
                               {"stage1_seconds", result->seconds},
                               {"stage1_cache_refreshes", result->cache_refreshes}}}};
    Status w = fit::WriteStage1Assets(a.out, result->params, ids, extra.dump());
    if (!w.ok()) return ReportError(w);
    std::cout << "stage 1: " << result->iterations_run << " iterations in " << std::round(result->seconds * 10) / 10
              << " s, held-out PSNR " << result->heldout_psnr_db << " dB (re-weighted estimate)\n"
              << "  beta_m " << result->params.beta_m() << ", beta_n " << result->params.beta_n() << ", alpha "
              << result->params.alpha_degrees() << " deg, eta " << result->params.eta() << "\n"
              << "  assets   " << a.out << "/appearance.json, sigma_a.exr, rotation.exr\n";
    return 0;
}

int RunStage2(const FitArgs& a, const capture::Capture& cap, stage2::Stage2Options o, const fit::Stage1Options& s1) {
    auto assets = fit::ReadStage1Assets(a.out);
    if (!assets.ok()) return ReportError(Status(assets.status().code(), StrCat("--stage 2 needs a stage-1 bundle in -o: ", assets.status().message())));
    if (assets->params.num_lights() != cap.lights.size())
        return ReportError(absl::InvalidArgumentError(StrCat("the stage-1 bundle in '", a.out, "' has gains for ", assets->params.num_lights(),
                                                             " lights but the capture has ", cap.lights.size(), ": fitted on another capture?")));
    o.bounces = s1.bounces;
    o.rr_depth = s1.rr_depth;
    o.checkpoint = std::filesystem::path(a.out) / "stage2.ckpt";
    stage2::Stage2Control control;
    control.resume = a.resume;
    if (!a.quiet) {
        bool tty = isatty(STDERR_FILENO) != 0;
        control.progress = [tty, last = std::string()](const stage2::Stage2Progress& p) mutable {
            if (p.phase != last && !last.empty()) std::cerr << (tty ? "\n" : "");
            bool changed = p.phase != last;
            last = p.phase;
            if (!tty && !changed && p.phase == "targets" && p.step != p.total) return;
            std::string label = p.phase == "targets" ? "stage 2 targets" : p.phase == "evaluate" ? "stage 2 held-out" : "stage 2 models";
            std::string detail = p.phase == "targets" ? "stage-1 renders" : StrCat("train MSE ", p.loss, " held-back ", Db(p.heldout_psnr_db));
            if (!tty && p.phase != "targets" && !changed) return;
            DrawBar(tty, label, p.step, p.total, detail, p.elapsed_s, p.eta_s);
        };
    }
    auto result = stage2::FitStage2(cap, assets->params, o, control);
    if (!a.quiet) std::cerr << "\n";
    if (!result.ok()) return ReportError(result.status());
    Status w = stage2::WriteStage2Assets(a.out, *result);
    if (!w.ok()) return ReportError(w);
    const stage2::Candidate& c = result->candidates[result->chosen];
    std::cout << "stage 2: " << result->candidates.size() << " models tried in " << std::round(result->seconds * 10) / 10
              << " s (" << result->passes << " passes); chose " << c.config.ToString() << ", " << c.coefficients
              << " coefficients (the paper's configuration would need " << result->paper_coefficients << ")\n"
              << "  held-out PSNR: stage 1 " << Db(result->heldout_psnr_stage1_db) << ", stage 1 + residual "
              << Db(result->heldout_psnr_db) << " over " << result->heldout_frames << " frames\n";
    for (int novel = 0; novel < 2; ++novel) {
        double base = 0, with = 0;
        int n = 0;
        for (const auto& h : result->heldout)
            if (h.novel_light == (novel == 1)) { base += h.psnr_stage1_db; with += h.psnr_db; ++n; }
        if (n) std::cout << "    " << (novel ? "novel lights:             " : "novel views, known lights:") << " stage 1 " << Db(base / n)
                         << ", with residual " << Db(with / n) << " (" << n << " frames)\n";
    }
    std::cout
              << "  assets   " << a.out << "/residual.bin, appearance.json (residual)\n";
    return 0;
}

int RunFit(const FitArgs& a) {
    if (a.stage != "1" && a.stage != "2" && a.stage != "both")
        return ReportError(absl::InvalidArgumentError(StrCat("--stage '", a.stage, "': expected 1, 2 or both")));
    auto cap = capture::LoadCapture(a.capture);
    if (!cap.ok()) return ReportError(cap.status());
    fit::Stage1Options o;
    stage2::Stage2Options o2;
    if (!a.config.empty()) {
        Status s = ApplyFitConfig(a.config, o, o2);
        if (!s.ok()) return ReportError(s);
    }
    std::error_code ec;
    std::filesystem::create_directories(a.out, ec);
    if (ec) return ReportError(absl::PermissionDeniedError(StrCat("-o '", a.out, "': ", ec.message())));
    if (a.stage != "2") {
        int rc = RunStage1(a, *cap, o);
        if (rc != 0 || a.stage == "1") return rc;
    }
    return RunStage2(a, *cap, o2, o);
}

}  // namespace

void AddFitCommands(CLI::App& app, Runner& run) {
    auto args = std::make_shared<FitArgs>();
    CLI::App* cmd = app.add_subcommand(
        "fit", "Fit the appearance of a capture. --local runs here: stage 1 (Chiang BSDF with absorption volume, "
               "rotation correctives and light gains, by re-weighted cached path tracing), then stage 2 (a residual of "
               "dual-level SH on Gaussians along the strands, a linear solve with the model size chosen on held-back lights); "
               "writes the asset bundle.");
    cmd->add_option("--local", args->capture, "Capture directory to fit on this machine")->required();
    cmd->add_option("-o,--out", args->out, "Asset bundle directory to write")->required();
    cmd->add_option("--stage", args->stage, "1 (physically based fit), 2 (light-aware residual on the stage-1 bundle in -o) or both")
        ->capture_default_str();
    cmd->add_option("--variant", args->variant, "orig (homogeneous sigma_a), nocorr (volume), full (volume + correctives)")
        ->capture_default_str();
    cmd->add_option("--config", args->config, "JSON fit configuration (iterations, batch, loss, volumes, rates, ...; stage-2 keys under \"stage2\")");
    cmd->add_option("--iterations", args->iterations, "Iterations (overrides --config)");
    cmd->add_option("--checkpoint", args->checkpoint, "Checkpoint file (default OUT/stage1.ckpt, every 25 iterations)");
    cmd->add_flag("--resume", args->resume, "Continue from the checkpoint when it exists");
    cmd->add_flag("--quiet", args->quiet, "No progress bar");
    cmd->callback([args, &run] { run = [args] { return RunFit(*args); }; });
}

}  // namespace groomlight::cli
