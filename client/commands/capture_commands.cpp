// groomlight capture check
#include <iostream>

#include <nlohmann/json.hpp>

#include "client/commands/commands.h"
#include "core/base/strings.h"
#include "core/capture/camera_formats.h"
#include "core/capture/capture_import.h"
#include "core/capture/manifest.h"
#include "core/scene/capture_validation.h"
#include "core/scene/frame_split.h"

namespace groomlight::cli {
namespace {

struct CheckArgs {
    std::string dir;
    bool json = false;
    bool shallow = false;
};

// `imported`: with --json, what `capture import` made, printed in the same document.
int RunCheck(const CheckArgs& args, const nlohmann::json* imported = nullptr) {
    capture::ManifestReport report;
    std::optional<capture::Capture> cap;
    const scene::CheckLevel level = args.shallow ? scene::CheckLevel::kManifest : scene::CheckLevel::kDeep;
    auto checked = scene::ValidateCapture(args.dir, level, &report);
    if (checked.ok()) {
        cap = std::move(*checked);
    } else if (report.ok()) {
        return ReportError(checked.status());  // no manifest to validate (missing, unreadable)
    } else {
        // The manifest parsed when only later levels found problems: show its summary too.
        auto manifest = capture::LoadCapture(args.dir);
        if (manifest.ok()) cap = std::move(*manifest);
    }
    const size_t test_frames = cap ? scene::FrameSplit(*cap).CountTest() : 0;
    if (args.json) {
        nlohmann::json j;
        if (imported) j["imported"] = *imported;
        j["capture"] = args.dir;
        j["valid"] = report.ok();
        j["errors"] = nlohmann::json::array();
        for (const auto& issue : report.issues)
            j["errors"].push_back({{"pointer", issue.pointer}, {"message", issue.message}});
        if (cap) {
            j["cameras"] = cap->cameras.size();
            j["lights"] = cap->lights.size();
            j["frames"] = cap->frames.size();
            j["test_frames"] = test_frames;
            j["strands"] = cap->hair.strands;
            j["head"] = cap->head ? cap->head->mesh : "";
        }
        std::cout << j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";  // any bytes in names
    } else if (report.ok()) {
        std::cout << "capture " << args.dir << " is valid\n"
                  << "  cameras  " << cap->cameras.size() << " (" << cap->cameras[0].width << "x"
                  << cap->cameras[0].height << " first)\n"
                  << "  lights   " << cap->lights.size() << "\n"
                  << "  frames   " << cap->frames.size() << " (" << test_frames << " held out by splits)\n"
                  << "  strands  " << cap->hair.strands << ", radius " << cap->hair.radius * 1e6 << " um\n"
                  << "  head     " << (cap->head ? cap->head->mesh : std::string("none")) << "\n";
    } else {
        std::cerr << "capture " << args.dir << " has " << report.issues.size() << " problem"
                  << (report.issues.size() == 1 ? "" : "s") << ":\n";
        for (const auto& issue : report.issues) std::cerr << "  " << issue.ToString() << "\n";
    }
    return report.ok() ? 0 : 2;
}

struct ImportArgs {
    capture::ImportOptions options;
    std::string out;
    std::vector<double> head_albedo, intensity;
    std::string test_cameras, test_lights;
    bool json = false;
};

std::vector<std::string> SplitList(const std::string& text) {
    std::vector<std::string> out;
    for (std::string_view v : SplitAny(text, ", ")) out.emplace_back(v);
    return out;
}

// Imports, then checks the result as `capture check` does (exit 2 with the problems if invalid).
int RunImport(ImportArgs a) {
    if (a.head_albedo.size() == 3) a.options.head_albedo = Vec3d(a.head_albedo[0], a.head_albedo[1], a.head_albedo[2]);
    if (a.intensity.size() == 3) a.options.default_intensity = Vec3d(a.intensity[0], a.intensity[1], a.intensity[2]);
    a.options.test_cameras = SplitList(a.test_cameras);
    a.options.test_lights = SplitList(a.test_lights);
    auto report = capture::ImportCapture(a.options, a.out);
    if (!report.ok()) return ReportError(report.status());
    if (a.json) {
        const nlohmann::json imported = {{"cameras", report->cameras},
                                         {"lights", report->lights},
                                         {"frames", report->frames},
                                         {"missing", report->missing},
                                         {"back_lit", report->back_lit}};
        return RunCheck(CheckArgs{a.out, true, false}, &imported);
    }
    std::cout << "imported " << a.out << ": " << report->cameras << " cameras, " << report->lights << " lights, "
              << report->frames << " frames (" << report->missing << " camera-light pairs have no image; "
              << report->back_lit << " back-lit, which the fits skip)\n";
    CheckArgs check;
    check.dir = a.out;
    return RunCheck(check);
}

struct ExportArgs {
    std::string dir, format, out, lights;
    bool json = false;
};

// The capture's cameras (and lights) in a lab's formats.
int RunExport(const ExportArgs& a) {
    auto cap = capture::LoadCapture(a.dir);
    if (!cap.ok()) return ReportError(cap.status());
    Status s = a.format == "nerfstudio" ? capture::WriteNerfstudio(cap->cameras, a.out)
        : a.format == "colmap-text"     ? capture::WriteColmapText(cap->cameras, a.out)
                                        : capture::WriteColmapBinary(cap->cameras, a.out);
    if (s.ok() && !a.lights.empty()) s = capture::WriteLightTableJson(cap->lights, a.lights);
    if (!s.ok()) return ReportError(s);
    if (a.json) {
        PrintJsonLine({{"wrote", a.out},
                       {"format", a.format},
                       {"cameras", cap->cameras.size()},
                       {"lights_file", a.lights},
                       {"lights", a.lights.empty() ? 0 : cap->lights.size()}});
        return 0;
    }
    std::cout << "wrote " << cap->cameras.size() << " cameras (" << a.format << ") to " << a.out
              << (a.lights.empty() ? "" : StrCat(" and ", cap->lights.size(), " lights to ", a.lights)) << "\n";
    return 0;
}

void AddImportCommand(CLI::App& capture, Runner& run) {
    auto a = std::make_shared<ImportArgs>();
    CLI::App* cmd = capture.add_subcommand(
        "import",
        "Make a capture folder from a lab's files: cameras (nerfstudio transforms.json or a COLMAP model, text or "
        "binary), a light table, OLAT images named by a pattern, the strands and the head. Files are hard-linked "
        "(copied across file systems); the result is then checked as `capture check` does");
    capture::ImportOptions& o = a->options;
    cmd->add_option("--cameras", o.cameras, "transforms.json (nerfstudio) or a COLMAP sparse model folder")->required();
    cmd->add_option("--lights", o.lights,
                    "Light table: .json ({\"lights\": [{id, position, intensity}]} or a light-stage "
                    "{\"positions\": [...]}) or .csv (id,x,y,z[,r,g,b])")
        ->required();
    cmd->add_option("--back-lit-degrees", o.back_lit_degrees,
                    "Mark a frame back-lit (the fits skip it) when its camera and light make more than this angle at "
                    "the hair's centre; 180 marks none")
        ->check(CLI::Range(0.0, 180.0))
        ->capture_default_str();
    cmd->add_option("--frames", o.frames,
                    "Image of each camera under each light, with {camera} and {light} replaced by their ids, e.g. "
                    "'olat/{camera}/{light}.exr'; pairs without a file are not frames")
        ->required();
    cmd->add_option("--masks", o.masks, "Hair mask of each camera, with {camera} replaced (optional)");
    cmd->add_option("--strands", o.strands, "Strand file (.hair, .data, .tfx, .ply)")->required();
    cmd->add_option("--head", o.head, "Head mesh (optional)");
    cmd->add_option("--head-albedo", a->head_albedo, "The head's linear albedo R G B (else stage 1 fits it)")
        ->expected(3);
    cmd->add_option("--scale", o.scale_to_meters, "Metres per unit of the strand and head files")
        ->capture_default_str();
    cmd->add_option("--radius", o.radius, "Fibre radius in metres")->capture_default_str();
    cmd->add_option("--basis", o.curve_basis, "Curve through each strand's points")
        ->check(CLI::IsMember({"linear", "bspline", "catmull_rom"}))
        ->capture_default_str();
    cmd->add_option("--intensity", a->intensity, "R G B intensity of lights the table gives none (default 1 1 1)")
        ->expected(3);
    cmd->add_option("--test-cameras", a->test_cameras, "Held-out camera ids, comma-separated");
    cmd->add_option("--test-lights", a->test_lights, "Held-out light ids, comma-separated");
    cmd->add_flag("--copy", o.copy, "Copy every file instead of hard-linking it");
    cmd->add_flag("--json", a->json, "Print what was imported and the check of the result as one JSON document");
    cmd->add_option("-o,--out", a->out, "Capture folder to write (absent or empty)")->required();
    cmd->callback([a, &run] { run = [a] { return RunImport(*a); }; });

    auto e = std::make_shared<ExportArgs>();
    CLI::App* ex = capture.add_subcommand("export", "Write a capture's cameras (and lights) in a lab's formats");
    ex->add_option("DIR", e->dir, "Capture directory")->required();
    ex->add_option("--format", e->format, "nerfstudio (a transforms.json), colmap-text or colmap-bin (a folder)")
        ->check(CLI::IsMember({"nerfstudio", "colmap-text", "colmap-bin"}))
        ->required();
    ex->add_option("-o,--out", e->out, "transforms.json path, or the COLMAP model folder")->required();
    ex->add_option("--lights", e->lights, "Also write the lights as a JSON light table here");
    ex->add_flag("--json", e->json, "Print one JSON line (what was written) instead of text");
    ex->callback([e, &run] { run = [e] { return RunExport(*e); }; });
}

}  // namespace

void AddCaptureCommands(CLI::App& app, Runner& run) {
    CLI::App* capture = app.add_subcommand("capture", "Work with capture directories (capture.json)");
    capture->require_subcommand(1);
    auto check = std::make_shared<CheckArgs>();
    CLI::App* cmd =
        capture->add_subcommand("check",
                                "Validate a capture: the manifest, then every image, mask, strand and head file. "
                                "Exit 0 when valid; otherwise every problem is listed with its JSON pointer");
    cmd->add_option("DIR", check->dir, "Capture directory (holds capture.json)")->required();
    cmd->add_flag("--json", check->json, "Print the result as JSON");
    cmd->add_flag("--shallow", check->shallow,
                  "Check the manifest and that its files exist, nothing more (default: also decode every image, mask, "
                  "strand and head file, and run the fit's prechecks)");
    cmd->callback([check, &run] { run = [check] { return RunCheck(*check); }; });
    AddImportCommand(*capture, run);
}

}  // namespace groomlight::cli
