// groomlight synth: write a synthetic OLAT capture with known truth from real strand geometry.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>

#include "client/commands/commands.h"
#include "client/commands/progress.h"
#include "core/base/strings.h"
#include "core/synth/synthesize.h"

namespace groomlight::cli {
namespace {

struct SynthArgs {
    std::string preset = "tiny", out, strands, head, config_file, data_dir;
    std::vector<std::string> overrides;
    std::optional<uint64_t> seed;
    std::optional<double> scale;
    bool overwrite = false, quiet = false, print_config = false, json = false;
};

std::string DefaultDataDir() {
    if (const char* env = std::getenv("GROOMLIGHT_DATA")) return env;
    return GROOMLIGHT_DEFAULT_DATA_DIR;
}

std::string HumanBytes(uint64_t b) {
    std::ostringstream s;
    s.precision(3);
    if (b >= (1ull << 30)) s << double(b) / double(1ull << 30) << " GiB";
    else if (b >= (1ull << 20)) s << double(b) / double(1ull << 20) << " MiB";
    else s << double(b) / 1024.0 << " KiB";
    return s.str();
}

int RunSynth(const SynthArgs& a) {
    auto config = synth::Preset(a.preset);
    if (!config.ok()) return ReportError(config.status());
    if (!a.config_file.empty()) {
        std::ifstream in(a.config_file);
        if (!in) return ReportError(absl::NotFoundError(StrCat("--config '", a.config_file, "': cannot read")));
        std::stringstream text;
        text << in.rdbuf();
        config = synth::SynthConfigFromJson(text.str(), *config);
        if (!config.ok()) return ReportError(Annotate(config.status(), StrCat("--config '", a.config_file, "'")));
    }
    if (!a.strands.empty()) config->strands = a.strands;
    if (!a.head.empty()) config->head = a.head == "none" ? "" : a.head;
    if (a.scale) config->scale_to_meters = *a.scale;
    if (a.seed) config->seed = *a.seed;
    for (const std::string& o : a.overrides) {
        config = synth::ApplyOverride(*config, o);
        if (!config.ok()) return ReportError(config.status());
    }
    if (a.print_config) {
        std::cout << synth::SynthConfigToJson(*config) << "\n";
        return 0;
    }
    if (a.out.empty()) return ReportError(absl::InvalidArgumentError("--out DIR is required"));
    synth::SynthControl control;
    control.overwrite = a.overwrite;
    if (!a.quiet) {
        // On a terminal a bar over the rendering, with each camera's line printed above it.
        const bool tty = isatty(STDERR_FILENO) != 0;
        control.progress = [tty](const std::string& m) {
            std::cerr << (tty ? "\r\033[K" : "") << "[synth] " << m << "\n";
        };
        if (tty)
            control.fraction = [start = std::chrono::steady_clock::now(), drawn = -1.0](double f) mutable {
                const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
                if (elapsed - drawn < 0.2 && f < 1) return;  // five redraws a second are enough
                drawn = elapsed;
                DrawBar(true, "synth: rendering", int(f * 1000), 1000, StrCat(int(f * 100), " %"), elapsed,
                        f > 0 ? elapsed / f * (1 - f) : 0);
            };
    }
    std::string data = a.data_dir.empty() ? DefaultDataDir() : a.data_dir;
    if (!a.quiet)
        std::cerr << "[synth] preset " << config->preset << ": " << config->rig.cameras << " cameras x "
                  << config->rig.lights << " lights at " << config->rig.width << "x" << config->rig.height
                  << ", strands " << config->strands << "\n";
    auto report = synth::Synthesize(*config, a.out, data, control);
    if (!report.ok()) return ReportError(report.status());
    const synth::SynthReport& r = *report;
    if (a.json) {
        PrintJsonLine({{"capture", a.out},
                       {"preset", config->preset},
                       {"seconds", r.seconds},
                       {"render_seconds", r.render_seconds},
                       {"bytes", r.bytes},
                       {"strands", r.strands},
                       {"points", r.points},
                       {"cameras", r.cameras},
                       {"lights", r.lights},
                       {"frames", r.frames},
                       {"test_frames", r.test_frames},
                       {"back_lit_frames", r.back_lit_frames},
                       {"tangent_error_degrees", r.tangent_degrees_measured},
                       {"noise_floor_median_db", r.floor_median_db},
                       {"noise_floor_min_db", r.floor_min_db}});
        return 0;
    }
    std::cout << "synth: wrote " << a.out << " (preset " << config->preset << ") in " << std::round(r.seconds * 10) / 10
              << " s (rendering " << std::round(r.render_seconds * 10) / 10 << " s), " << HumanBytes(r.bytes) << "\n"
              << "  strands     " << r.strands << " (" << r.points << " points)\n"
              << "  rig         " << r.cameras << " cameras x " << r.lights << " lights = " << r.frames << " frames, "
              << r.test_frames << " held out, " << r.back_lit_frames << " back-lit\n"
              << "  reference   tangent error " << std::round(r.tangent_degrees_measured * 100) / 100
              << " deg (mean); light error " << config->imperfection.light_position_error * 100 << " cm, "
              << config->imperfection.light_intensity_error * 100 << " %\n"
              << "  noise floor held-out truth PSNR " << r.floor_median_db << " dB median, " << r.floor_min_db
              << " dB min (truth/truth.json)\n"
              << "  preview     " << a.out << "/preview/contact_sheet.png\n";
    return 0;
}

}  // namespace

void AddSynthCommands(CLI::App& app, Runner& run) {
    auto args = std::make_shared<SynthArgs>();
    CLI::App* cmd = app.add_subcommand(
        "synth",
        "Write a synthetic OLAT capture of real strand geometry with known truth: capture.json, noisy "
        "training images, noise-free held-out images, masks, reference strands (with tangent error), head, "
        "and truth/ (true parameters, lights, strands, noise floor) that fitting never reads.\n"
        "Presets: tiny (seconds, for tests), small, demo, blond, dark. Any configuration field can be set "
        "with --set PATH=VALUE, e.g. --set imperfection/tangent_degrees=0 --set rig/lights=12; "
        "--print-config shows them all.");
    cmd->add_option("--preset", args->preset, "tiny, small, demo, blond or dark")
        ->check(CLI::IsMember({"tiny", "small", "demo", "blond", "dark"}))
        ->capture_default_str();
    cmd->add_option("--out", args->out, "Output capture directory (must be empty or absent unless --overwrite)");
    cmd->add_option("--strands", args->strands,
                    "Strand file instead of the preset's (relative to the data folder or absolute)");
    cmd->add_option("--head", args->head, "Head mesh instead of the preset's, or 'none'");
    cmd->add_option("--scale", args->scale, "Metres per unit of the strand and head files");
    cmd->add_option("--seed", args->seed, "Random seed (same seed, same capture)");
    cmd->add_option("--config", args->config_file, "JSON file with configuration fields to override");
    cmd->add_option("--set", args->overrides, "Override one field: PATH=VALUE (JSON value), repeatable");
    cmd->add_option("--data", args->data_dir,
                    "Data folder for relative paths (default $GROOMLIGHT_DATA or the build's shared data)");
    cmd->add_flag("--overwrite", args->overwrite, "Replace a non-empty output directory");
    cmd->add_flag("--print-config", args->print_config, "Print the resolved configuration as JSON and exit");
    cmd->add_flag("--quiet", args->quiet, "No progress on stderr");
    cmd->add_flag("--json", args->json, "Print the summary as one JSON object (and nothing else on stdout)");
    cmd->callback([args, &run] { run = [args] { return RunSynth(*args); }; });
}

}  // namespace groomlight::cli
