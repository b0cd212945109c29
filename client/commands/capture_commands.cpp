// groomlight capture check
#include <iostream>

#include <nlohmann/json.hpp>

#include "client/commands/commands.h"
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

int RunCheck(const CheckArgs& args) {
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
}

}  // namespace groomlight::cli
