// groomlight: the GroomLight command-line tool.
#include <iostream>

#include "client/commands/commands.h"
#include "core/base/log.h"
#include "core/base/strings.h"
#include "core/base/version.h"

namespace groomlight::cli {

int ReportError(const absl::Status& status) {
    std::cerr << "groomlight: error: " << status.message() << "\n";
    return ExitCodeFor(status);
}

void PrintJsonLine(const nlohmann::json& value) {
    std::cout << value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << "\n" << std::flush;
}

}  // namespace groomlight::cli

int main(int argc, char** argv) {
    using namespace groomlight;
    CLI::App app{
        "GroomLight: relightable hair appearance from light-stage captures.\n"
        "Inspect and convert strand files, validate and synthesise captures, evaluate and render "
        "the hair BSDF, fit captures here (fit --local), score fits (eval) or on a groomlightd server (upload, submit, "
        "watch, "
        "download, or run for all of it)."};
    app.require_subcommand(1);
    app.set_version_flag("--version", StrCat("groomlight ", kVersion, " (git ", kGitDescribe, ")"));
    std::string log_level = "warn";
    app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")->capture_default_str();
    cli::Runner run;
    cli::AddStrandsCommands(app, run);
    cli::AddCaptureCommands(app, run);
    cli::AddBsdfCommands(app, run);
    cli::AddRenderCommands(app, run);
    cli::AddSynthCommands(app, run);
    cli::AddFitCommands(app, run);
    cli::AddExportCommands(app, run);
    cli::AddEditCommands(app, run);
    cli::AddEvalCommands(app, run);
    cli::AddServiceCommands(app, run);
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) { return app.exit(e); } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        // Prints the message and a pointer to --help; --version is a success.
        return app.exit(e) == 0 ? 0 : 2;
    }
    if (!InitLogging(log_level)) {
        std::cerr << "groomlight: error: --log-level: unknown level '" << log_level << "'\n";
        return 2;
    }
    if (!run) {
        std::cerr << app.help();
        return 2;
    }
    try {
        return run();
    } catch (const std::bad_alloc&) {
        // The command line names the inputs: one of them declares more data than memory holds.
        std::string command;
        for (int i = 1; i < argc; ++i) command += StrCat(i > 1 ? " " : "", argv[i]);
        std::cerr << "groomlight: error: out of memory running '" << command
                  << "': an input declares more data than this machine can hold\n";
        return 1;
    } catch (const std::exception& e) {
        std::cerr << "groomlight: internal error: " << e.what() << "\n";
        return 1;
    }
}
