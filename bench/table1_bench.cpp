// Table 1 on our synthetic captures: every method fitted by `groomlight fit --local` and scored
// by `groomlight eval` on the held-out frames (novel views x novel lights) in PSNR, SSIM and
// FLIP, with fit time, peak memory and fitted parameters; the noise floors beside them; a
// picture of one novel view under a novel light per method beside the truth; and the model
// economy: the capacity each capture's selection chose against the paper's configuration.
//
//   bench_table1 [--captures tiny,small,dark,blond,demo] [--out DIR] [--eval-spp N] [--demo-eval-spp N]
//                [--paper small] [--refit]
//
// Methods:
//   HairInverse-like   the homogeneous Chiang BSDF, its 7 global parameters only (no light gains)
//   GaussianHair-like  dual-SH Gaussians on the strands fitted to the whole image, no BSDF
//   ours orig          homogeneous BSDF with light gains (the paper's "original BSDF")
//   ours nocorr        + the scalp-aligned absorption volume
//   ours full          + rotation correctives, kept only when they pay on held-back lights
//   ours full + residual  + the stage-2 residual, capacity selected per capture
//   paper configuration   (economy only) the residual at l = 3, k = 8 on every strand
// Fits and scores are kept under OUT/<capture>/<method>/ and reused unless --refit.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "bench/bench_tools.h"
#include "core/base/strings.h"
#include "core/capture/image_io.h"
#include "core/evaluation/fitted_bundle.h"
#include "core/synth/synthesize.h"

using namespace groomlight;
using namespace groomlight::bench;
using nlohmann::json;

namespace {

struct Method {
    std::string key, name;
    FitSpec spec;
    std::string from;  ///< stage-2 methods: the method whose stage-1 bundle they start from
    bool add_from_time = false;  ///< the fit time includes the stage-1 method's
};

std::vector<Method> Methods(bool paper) {
    std::vector<Method> m;
    m.push_back({"hairinverse", "HairInverse-like", {"1", "orig", {{"lr_gains", 0}}, {}}, "", false});
    m.push_back({"gaussianhair",
                 "GaussianHair-like",
                 {"2", "", {{"stage2", {{"whole_image", true}}}}, {}},
                 "hairinverse",
                 false});
    m.push_back({"orig", "ours orig", {"1", "orig", json::object(), {}}, "", false});
    m.push_back({"nocorr", "ours nocorr", {"1", "nocorr", json::object(), {}}, "", false});
    m.push_back({"full", "ours full", {"1", "full", json::object(), {}}, "", false});
    m.push_back({"full_residual", "ours full + residual", {"2", "", json::object(), {}}, "full", true});
    if (paper)
        m.push_back({"paper_residual",
                     "ours full + residual, paper configuration",
                     {"2",
                      "",
                      {{"stage2",
                        {{"select", false},
                         {"view_degree", 3},
                         {"light_degree", 3},
                         {"anchors", 8},
                         {"strand_fraction", 1.0}}}},
                      {}},
                     "full",
                     true});
    return m;
}

double Num(const json& j, const char* a, const char* b, const char* c) {
    if (!j.is_object() || !j.contains(a) || !j[a].contains(b) || !j[a][b].contains(c) || !j[a][b][c].is_number())
        return NAN;
    return j[a][b][c].get<double>();
}

std::string Fmt(const char* f, double v) {
    if (!std::isfinite(v)) return "–";
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}

std::string Seconds(double s) { return s < 120 ? Fmt("%.0f s", s) : Fmt("%.1f min", s / 60); }

// The frame the figure shows: a novel view under a novel light (else any held-out frame).
size_t FigureFrame(const json& eval) {
    for (const json& f : eval["frames"])
        if (f["novel_view"].get<bool>() && f["novel_light"].get<bool>()) return f["frame"].get<size_t>();
    return eval["frames"][0]["frame"].get<size_t>();
}

// Renders the figure's frame with a bundle (in-process: the evaluation's own renderer).
bool RenderFigure(const fs::path& capture_dir, const fs::path& bundle, size_t frame, int spp, const fs::path& png) {
    auto groom = scene::LoadCaptureGroom(capture_dir);
    if (!groom.ok()) return false;
    auto b = evaluation::LoadFittedBundle(bundle, *groom);
    if (!b.ok()) return false;
    render::RenderSettings rs;
    rs.spp = spp;
    rs.max_bounces = 4;
    rs.rr_depth = 3;
    auto images = evaluation::RenderBundleFrames(*b, *groom, {frame}, rs);
    if (!images.ok()) return false;
    const capture::Image& rgba = (*images)[0];
    capture::Image rgb(rgba.width, rgba.height, 3);  // the picture, without the coverage in alpha
    for (int y = 0; y < rgb.height; ++y)
        for (int x = 0; x < rgb.width; ++x)
            for (int c = 0; c < 3; ++c) rgb.at(x, y, c) = rgba.at(x, y, c);
    return capture::WritePng(png, rgb).ok();
}

struct Table1Args {
    std::vector<std::string> captures{"tiny", "small", "dark", "blond", "demo"}, paper{"small"};
    fs::path out = fs::path(GROOMLIGHT_BENCH_DATA) / "table1";
    int eval_spp = 64, demo_eval_spp = 32;
    bool refit = false;
};

bool ParseArgs(int argc, char** argv, Table1Args& a) {
    for (int i = 1; i < argc; ++i) {
        auto next = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
        if (!std::strcmp(argv[i], "--captures")) a.captures = SplitList(next());
        else if (!std::strcmp(argv[i], "--paper")) a.paper = SplitList(next());
        else if (!std::strcmp(argv[i], "--out")) a.out = next();
        else if (!std::strcmp(argv[i], "--eval-spp")) a.eval_spp = std::atoi(next().c_str());
        else if (!std::strcmp(argv[i], "--demo-eval-spp")) a.demo_eval_spp = std::atoi(next().c_str());
        else if (!std::strcmp(argv[i], "--refit")) a.refit = true;
        else {
            std::fprintf(stderr,
                         "usage: bench_table1 [--captures tiny,small,dark,blond,demo] [--out DIR] [--eval-spp N] "
                         "[--demo-eval-spp N] [--paper small] [--refit]\n");
            return false;
        }
    }
    return true;
}

// The table's row of one method, and the figure's image of it.
std::string MethodRow(const std::string& name, const FitRun& f, const json& e) {
    return StrCat("| ", name, " | ", Fmt("%.2f", Num(e, "mean", "score", "psnr_db")), " | ",
                  Fmt("%.4f", Num(e, "mean", "score", "ssim")), " | ", Fmt("%.4f", Num(e, "mean", "score", "flip")),
                  " | ", Fmt("%.2f", Num(e, "novel_lights", "score", "psnr_db")), " | ",
                  Fmt("%.2f", Num(e, "novel_views_known_lights", "score", "psnr_db")), " | ", Seconds(f.seconds), " | ",
                  Fmt("%.0f MiB", f.peak_mib), " | ", e.value("parameters", size_t(0)), " |\n");
}

// Floors of the comparison (the prediction's: ours full + residual).
std::string FloorsLine(const json& e, int spp) {
    return StrCat("\nNoise floors (", spp, " spp): two renders of ours full + residual differ by ",
                  Fmt("%.2f", Num(e, "mean", "prediction_floor", "psnr_db")), " dB / SSIM ",
                  Fmt("%.4f", Num(e, "mean", "prediction_floor", "ssim")), " / FLIP ",
                  Fmt("%.4f", Num(e, "mean", "prediction_floor", "flip")), "; the truth's two renders by ",
                  Fmt("%.2f", Num(e, "mean", "truth_floor", "psnr_db")), " dB / SSIM ",
                  Fmt("%.4f", Num(e, "mean", "truth_floor", "ssim")), " / FLIP ",
                  Fmt("%.4f", Num(e, "mean", "truth_floor", "flip")), ". ", e["mean"].value("frames", 0), " frames.\n");
}

// The capacity the selection chose on one capture, from its full + residual bundle.
std::string EconomyRow(const std::string& preset, const fs::path& root, const std::map<std::string, json>& evals) {
    json a = ReadJson(root / "full_residual" / "appearance.json");
    if (!a.is_object() || !a.contains("residual") || !evals.count("full_residual")) return "";
    const json& r = a["residual"];
    const json& sz = a["stage1"]["sigma_a"]["size"];
    const bool kept = a.contains("correctives") && a["correctives"].value("kept", false);
    const bool dropped = r.value("dropped", false);
    return StrCat("| ", preset, " | ", sz.value("layers", 0), " x ", sz.value("height", 0), " x ", sz.value("width", 0),
                  " | ", kept ? "kept" : "dropped", " | ", dropped ? "–" : std::to_string(r.value("view_degree", 0)),
                  " | ", dropped ? "–" : std::to_string(r.value("light_degree", 0)), " | ",
                  dropped ? "–" : std::to_string(r.value("anchors", 0)), " | ",
                  dropped ? "residual dropped" : Fmt("%.0f %%", 100 * r.value("strand_fraction", 0.0)), " | ",
                  Fmt("%g", r.value("ridge", 0.0)), " | ", r.value("coefficients", size_t(0)), " | ",
                  r.value("paper_coefficients", size_t(0)), " | ",
                  Fmt("%.2f dB", Num(evals.at("full_residual"), "mean", "score", "psnr_db")), " | ",
                  evals.count("paper_residual")
                      ? Fmt("%.2f dB", Num(evals.at("paper_residual"), "mean", "score", "psnr_db"))
                      : std::string("not fitted"),
                  " |\n");
}

// One capture: every method fitted and evaluated, its table, floors, figure and economy row.
// False when the capture cannot be made.
bool BenchCapture(const std::string& preset, const Table1Args& args, const fs::path& log, std::string& md,
                  std::string& economy, json& figures) {
    const fs::path cap = args.out / preset / "capture", root = args.out / preset;
    std::printf("== %s\n", preset.c_str());
    std::fflush(stdout);
    Status made = synth::EnsurePresetCapture(preset, cap, GROOMLIGHT_SHARED_DATA);
    if (!made.ok()) {
        std::fprintf(stderr, "%s\n", std::string(made.message()).c_str());
        return false;
    }
    const int spp = preset == "demo" ? args.demo_eval_spp : args.eval_spp;
    const bool with_paper = std::find(args.paper.begin(), args.paper.end(), preset) != args.paper.end();
    std::map<std::string, FitRun> fits;
    std::map<std::string, json> evals;
    md += StrCat("\n## `", preset,
                 "`\n\n| method | PSNR dB | SSIM | FLIP | novel lights PSNR dB | novel views, known lights PSNR dB | "
                 "fit time | peak memory | parameters |\n|---|---|---|---|---|---|---|---|---|\n");
    json fig = {{"capture", preset}, {"images", json::array()}};
    size_t frame = 0;
    for (const Method& m : Methods(with_paper)) {
        FitSpec spec = m.spec;
        if (!m.from.empty()) spec.stage1_from = root / m.from;
        std::printf("  %-44s", m.name.c_str());
        std::fflush(stdout);
        FitRun f = FitOnce(cap, root / m.key, spec, args.refit, log);
        if (!f.ok) {
            std::printf(" fit failed (see %s)\n", log.c_str());
            md += StrCat("| ", m.name, " | fit failed | | | | | | | |\n");
            continue;
        }
        if (m.add_from_time) f.seconds += fits[m.from].seconds;
        fits[m.key] = f;
        json e = EvalOnce(cap, root / m.key, spp, 4, args.refit, log);
        if (e.is_null()) {
            std::printf(" eval failed\n");
            continue;
        }
        evals[m.key] = e;
        std::printf(" %6.2f dB  SSIM %.4f  FLIP %.4f  fit %7.1f s  %6.0f MiB  %zu parameters\n",
                    Num(e, "mean", "score", "psnr_db"), Num(e, "mean", "score", "ssim"),
                    Num(e, "mean", "score", "flip"), f.seconds, f.peak_mib, e.value("parameters", size_t(0)));
        std::fflush(stdout);
        md += MethodRow(m.name, f, e);
        if (m.key == "paper_residual") continue;  // the figure shows the table's methods
        if (fig["images"].empty()) frame = FigureFrame(e);
        const fs::path png = root / "figure" / (m.key + ".png");
        fs::create_directories(png.parent_path());
        if (RenderFigure(cap, root / m.key, frame, spp, png))
            fig["images"].push_back({{"path", png.string()}, {"label", m.name}});
    }
    if (evals.count("full_residual")) md += FloorsLine(evals["full_residual"], spp);
    // The truth of the figure's frame: the capture's own image.
    auto c = capture::LoadCapture(cap);
    if (c.ok() && frame < c->frames.size()) {
        auto img = capture::ReadImage(c->Resolve(c->frames[frame].image));
        const fs::path png = root / "figure" / "truth.png";
        if (img.ok() && capture::WritePng(png, *img).ok())
            fig["images"].push_back({{"path", png.string()}, {"label", "truth"}});
        fig["frame"] = StrCat(c->cameras[c->frames[frame].camera].id, " under ", c->lights[c->frames[frame].light].id);
    }
    fig["output"] = (args.out / StrCat("table1_", preset, ".png")).string();
    figures.push_back(fig);
    md += StrCat("\nFigure: `table1_", preset, ".png` (", fig.value("frame", std::string("")),
                 ", a novel view under a novel light).\n");
    economy += EconomyRow(preset, root, evals);
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    Table1Args args;
    if (!ParseArgs(argc, argv, args)) return 2;
    fs::create_directories(args.out);
    const fs::path log = args.out / "bench_table1.log";
    std::string md =
        "# Table 1 on synthetic captures\n\nHeld-out frames (novel views and novel lights, back-lit frames "
        "excluded), `groomlight eval`: PSNR, SSIM and FLIP on exposed, [0,1]-clamped, sRGB-encoded images in the "
        "hair mask; each score is of the mean of two renders. Fit time and peak memory are those of "
        "`groomlight fit --local` on this machine (2 cores). Made by `build/bin/bench_table1`.\n";
    std::string economy =
        "\n## Model economy\n\nThe capacity each capture's selection chose (stage 1: homogeneous "
        "absorption or a volume at the resolution chosen, and the correctives; stage 2: l_v, l_l, k, strand fraction, "
        "ridge), against the paper's configuration (l = 3, k = 8, every strand). Each fit chooses its "
        "bounces (`model/bounces`), and the evaluation renders at 4.\n\n"
        "| capture | absorption volume | correctives | l_v | l_l | k | strands | ridge | coefficients | paper's | "
        "held-out PSNR (chosen) | held-out PSNR (paper's) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    json figures = json::array();
    for (const std::string& preset : args.captures)
        if (!BenchCapture(preset, args, log, md, economy, figures)) return 1;
    WriteText(args.out / "table1.md", md + economy);
    WriteText(args.out / "figures.json", figures.dump(2));
    if (!Plot({"table1", (args.out / "figures.json").string()}, log))
        std::fprintf(stderr, "plotting failed (see %s)\n", log.c_str());
    std::printf("\n%s%s\nwrote %s and the figures table1_<capture>.png\n", md.c_str(), economy.c_str(),
                (args.out / "table1.md").c_str());
    return 0;
}
