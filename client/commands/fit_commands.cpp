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

namespace groomlight::cli {
namespace {

using nlohmann::json;

struct FitArgs {
    std::string capture, out, config, variant = "full", checkpoint;
    int stage = 1;
    std::optional<int> iterations;
    bool resume = false, quiet = false;
};

// Fit configuration file: every key optional, unknown keys are errors naming them.
Status ApplyFitConfig(const std::string& path, fit::Stage1Options& o) {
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

int RunFit(const FitArgs& a) {
    if (a.stage != 1) return ReportError(absl::UnimplementedError("--stage: only stage 1 is available so far"));
    auto cap = capture::LoadCapture(a.capture);
    if (!cap.ok()) return ReportError(cap.status());
    fit::Stage1Options o;
    auto variant = fit::ParseVariant(a.variant);
    if (!variant.ok()) return ReportError(variant.status());
    o.variant = *variant;
    if (!a.config.empty()) {
        Status s = ApplyFitConfig(a.config, o);
        if (!s.ok()) return ReportError(s);
    }
    if (a.iterations) o.iterations = *a.iterations;
    o.checkpoint = a.checkpoint.empty() ? std::filesystem::path(a.out) / "stage1.ckpt" : std::filesystem::path(a.checkpoint);
    if (o.checkpoint_every == 0) o.checkpoint_every = 25;
    std::error_code ec;
    std::filesystem::create_directories(a.out, ec);
    if (ec) return ReportError(absl::PermissionDeniedError(StrCat("-o '", a.out, "': ", ec.message())));
    fit::Stage1Control control;
    control.resume = a.resume;
    if (!a.quiet) {
        // A redrawn bar on a terminal; one line per tenth of the run in a log file.
        bool tty = isatty(STDERR_FILENO) != 0;
        control.progress = [tty](const fit::Stage1Progress& p) {
            if (!tty && p.iteration != p.total && (p.iteration * 10) / p.total == ((p.iteration - 1) * 10) / p.total) return;
            int bar = 30 * p.iteration / p.total;
            std::cerr << (tty ? "\r" : "") << "stage 1 [" << std::string(size_t(bar), '#') << std::string(size_t(30 - bar), ' ') << "] "
                      << p.iteration << "/" << p.total << " loss " << p.loss;
            if (p.heldout_psnr_db != 0) std::cerr << " held-out " << std::round(p.heldout_psnr_db * 100) / 100 << " dB";
            std::cerr << ", " << int(p.elapsed_s) << " s, ETA " << int(p.eta_s) << " s   " << (tty ? "" : "\n") << std::flush;
        };
    }
    auto result = fit::FitStage1(*cap, o, control);
    if (!a.quiet) std::cerr << "\n";
    if (!result.ok()) return ReportError(result.status());
    std::vector<std::string> ids;
    for (const auto& l : cap->lights) ids.push_back(l.id);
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

}  // namespace

void AddFitCommands(CLI::App& app, Runner& run) {
    auto args = std::make_shared<FitArgs>();
    CLI::App* cmd = app.add_subcommand(
        "fit", "Fit the appearance of a capture. --local runs here (stage 1: Chiang BSDF with absorption volume, "
               "rotation correctives and light gains, by re-weighted cached path tracing) and writes the asset bundle.");
    cmd->add_option("--local", args->capture, "Capture directory to fit on this machine")->required();
    cmd->add_option("-o,--out", args->out, "Asset bundle directory to write")->required();
    cmd->add_option("--stage", args->stage, "Stage to run (1)")->capture_default_str();
    cmd->add_option("--variant", args->variant, "orig (homogeneous sigma_a), nocorr (volume), full (volume + correctives)")
        ->capture_default_str();
    cmd->add_option("--config", args->config, "JSON fit configuration (iterations, batch, loss, volumes, rates, ...)");
    cmd->add_option("--iterations", args->iterations, "Iterations (overrides --config)");
    cmd->add_option("--checkpoint", args->checkpoint, "Checkpoint file (default OUT/stage1.ckpt, every 25 iterations)");
    cmd->add_flag("--resume", args->resume, "Continue from the checkpoint when it exists");
    cmd->add_flag("--quiet", args->quiet, "No progress bar");
    cmd->callback([args, &run] { run = [args] { return RunFit(*args); }; });
}

}  // namespace groomlight::cli
