// groomlight eval: a fitted bundle scored on its capture's frames (held-out by default) in PSNR,
// SSIM and FLIP, every number beside the noise floors it must be read against; groomlight report:
// the same scores on an HTML page with the fit's images, curves and model choices.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "client/commands/commands.h"
#include "client/commands/progress.h"
#include "core/base/strings.h"
#include "core/evaluation/fit_report.h"
#include "core/evaluation/heldout_eval.h"

namespace groomlight::cli {
namespace {

struct EvalArgs {
    std::string capture, assets, split = "test", out;
    int spp = 128, bounces = 0;
    uint64_t seed = 7;
    bool json = false, back_lit = false, no_residual = false, quiet = false;
};

std::string Row(const std::string& what, const metrics::DisplayScores& s) {
    char line[160];
    std::snprintf(line, sizeof line, "%-38s %7.2f %7.4f %7.4f", what.c_str(), s.psnr_db, s.ssim, s.flip);
    return line;
}

void PrintMeans(const std::string& name, const evaluation::ScoreMeans& m) {
    if (m.frames == 0) return;
    char header[160];
    std::snprintf(header, sizeof header, "%-38s PSNR dB    SSIM    FLIP",
                  StrCat(name, " (", m.frames, " frames)").c_str());
    std::cout << "\n"
              << header << "\n"
              << Row("  score (mean of two renders)", m.score) << "\n"
              << Row("  floor: prediction (render vs render)", m.prediction_floor) << "\n";
    if (m.truth_frames > 0) std::cout << Row("  floor: truth (render vs render)", m.truth_floor) << "\n";
}

// The scoring options eval and report share, with a bar per camera unless --quiet.
StatusOr<evaluation::EvalOptions> ScoringOptions(const EvalArgs& a, const char* bar) {
    evaluation::EvalOptions o;
    GROOMLIGHT_ASSIGN_OR_RETURN(o.split, evaluation::ParseSplit(a.split));
    o.include_back_lit = a.back_lit;
    o.with_residual = !a.no_residual;
    o.spp = a.spp;
    o.bounces = a.bounces;
    o.seed = a.seed;
    if (a.spp < 1) return absl::InvalidArgumentError("--spp must be at least 1");
    const auto start = std::chrono::steady_clock::now();
    if (!a.quiet) {
        bool tty = isatty(STDERR_FILENO) != 0;
        o.progress = [tty, start, bar](int done, int total) {
            double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            DrawBar(tty, bar, done, total, "cameras", el, done > 0 ? el * (total - done) / done : 0);
        };
    }
    return o;
}

int RunEval(const EvalArgs& a) {
    auto o = ScoringOptions(a, "eval");
    if (!o.ok()) return ReportError(o.status());
    auto report = evaluation::EvaluateBundle(a.capture, a.assets, *o);
    if (!report.ok()) return ReportError(report.status());
    const std::string json = evaluation::EvalReportJson(*report);
    if (!a.out.empty()) {
        std::ofstream f(a.out);
        f << json << "\n";
        if (!f) return ReportError(absl::PermissionDeniedError(StrCat("--out: cannot write '", a.out, "'")));
    }
    if (a.json) {
        std::cout << json << "\n";
        return 0;
    }
    std::cout
        << "frame  camera   light    kind          PSNR dB    SSIM    FLIP | prediction floor        | truth floor\n";
    for (const evaluation::FrameEval& f : report->frames) {
        char line[256];
        std::string kind = f.novel_view && f.novel_light ? "novel both"
            : f.novel_view                               ? "novel view"
            : f.novel_light                              ? "novel light"
                                                         : "train";
        int n =
            std::snprintf(line, sizeof line, "%5zu  %-8s %-8s %-12s %8.2f %7.4f %7.4f | %6.2f %6.4f %6.4f", f.frame,
                          f.camera.c_str(), f.light.c_str(), kind.c_str(), f.score.psnr_db, f.score.ssim, f.score.flip,
                          f.prediction_floor.psnr_db, f.prediction_floor.ssim, f.prediction_floor.flip);
        if (f.truth_floor && n > 0)
            std::snprintf(line + n, sizeof line - size_t(n), " | %6.2f %6.4f %6.4f", f.truth_floor->psnr_db,
                          f.truth_floor->ssim, f.truth_floor->flip);
        std::cout << line << "\n";
    }
    PrintMeans("all", report->all);
    PrintMeans("novel lights", report->novel_lights);
    PrintMeans("novel views, known lights", report->novel_views_known_lights);
    std::cout << "\n"
              << report->parameters << " fitted parameters"
              << (report->residual_only  ? " (residual alone, no BSDF)"
                      : report->residual ? " (stage 1 + residual)"
                                         : " (stage 1)")
              << "; " << a.spp << " spp; " << std::round(report->seconds * 10) / 10 << " s\n";
    if (report->non_finite > 0)
        std::cout << "warning: " << report->non_finite << " non-finite values were counted as black\n";
    return 0;
}

int RunReport(const EvalArgs& a, int sheet_frames) {
    evaluation::ReportOptions ro;
    auto o = ScoringOptions(a, "report");
    if (!o.ok()) return ReportError(o.status());
    ro.eval = *o;
    ro.sheet_frames = sheet_frames;
    auto out = evaluation::WriteFitReport(a.capture, a.assets, a.out, ro);
    if (!out.ok()) return ReportError(out.status());
    if (a.json) {
        nlohmann::json images = nlohmann::json::array();
        for (const auto& p : out->images) images.push_back(p.string());
        PrintJsonLine({{"html", out->html.string()},
                       {"images", images},
                       {"eval", nlohmann::json::parse(evaluation::EvalReportJson(out->eval))}});
        return 0;
    }
    std::cout << "report: " << out->html.string() << " (" << out->images.size() << " images beside it in "
              << (std::filesystem::path(a.out) / "images").string() << ")\n"
              << "held-out linear PSNR " << Db(out->eval.all.linear_psnr_db) << " over " << out->eval.all.frames
              << " frames; open it in a browser: xdg-open " << out->html.string() << "\n";
    return 0;
}

void AddScoringOptions(CLI::App* cmd, EvalArgs& a) {
    cmd->add_option("--capture", a.capture, "Capture directory")->required();
    cmd->add_option("--assets", a.assets, "Asset bundle (groomlight fit / download)")->required();
    cmd->add_option("--split", a.split, "test (held-out: test cameras or test lights), train, or all")
        ->check(CLI::IsMember({"test", "train", "all"}))
        ->capture_default_str();
    cmd->add_option("--spp", a.spp, "Samples per pixel of each render")->capture_default_str();
    cmd->add_option("--bounces", a.bounces,
                    "Scattering events per path (default: the bundle's, the depth its fit chose)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--seed", a.seed, "Seed of the first render; the second uses another")->capture_default_str();
    cmd->add_flag("--back-lit", a.back_lit, "Score back-lit frames too (the fits skip them)");
    cmd->add_flag("--no-residual", a.no_residual, "Score stage 1 alone");
    cmd->add_flag("--quiet", a.quiet, "No progress bar");
}

void AddReportCommand(CLI::App& app, Runner& run) {
    auto a = std::make_shared<EvalArgs>();
    auto sheet = std::make_shared<int>(6);
    CLI::App* cmd = app.add_subcommand(
        "report",
        "Write one self-contained HTML page (images inlined; PNGs also written under OUT/images) for a fitted bundle "
        "on its capture: the held-out quality beside its noise floors (eval's numbers: `report` scores the frames as "
        "`eval` does with the same options), a labelled contact sheet of capture / prediction / error, the fit's "
        "loss and held-out curves, the parameters with the model chosen and why (bounces, correctives, residual), "
        "timings, peak memory and the fit's speed/accuracy point.");
    AddScoringOptions(cmd, *a);
    cmd->add_option("-o,--out", a->out, "Folder for report.html and images/ (created)")->required();
    cmd->add_option("--sheet-frames", *sheet, "Rows of the contact sheet, spread over the scored frames")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    cmd->add_flag("--json", a->json, "Print the page's path, its images and eval's report as one JSON line");
    cmd->callback([a, sheet, &run] { run = [a, sheet] { return RunReport(*a, *sheet); }; });
}

}  // namespace

void AddEvalCommands(CLI::App& app, Runner& run) {
    auto a = std::make_shared<EvalArgs>();
    CLI::App* cmd = app.add_subcommand(
        "eval",
        "Score a fitted bundle on its capture: render every frame of the split twice (independent seeds) and report "
        "PSNR, "
        "SSIM and FLIP per frame and their means, on exposed, [0,1]-clamped, sRGB-encoded images in the hair mask. "
        "Each score is of the mean of the two renders against the capture's image, beside two noise floors: the "
        "metric between the two renders (prediction) and, for synthetic captures, between the two renders of the "
        "truth in truth/pair_a and truth/pair_b. A score at its floor cannot be told from noise.");
    AddScoringOptions(cmd, *a);
    cmd->add_flag("--json", a->json, "Print the report as JSON (groomlight.eval/1) instead of the table");
    cmd->add_option("--out", a->out, "Also write the JSON report to this file");
    cmd->callback([a, &run] { run = [a] { return RunEval(*a); }; });
    AddReportCommand(app, run);
}

}  // namespace groomlight::cli
