// Sub-command registration for the groomlight CLI. Each Add*Commands attaches its sub-commands
// to `app`; when one is selected, its callback stores the work to run in `run`, which returns a
// process exit code (0 success, 2 invalid input, 3 not found, 1 other failure).
#pragma once

#include <functional>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace groomlight::cli {

using Runner = std::function<int()>;

void AddStrandsCommands(CLI::App& app, Runner& run);
void AddCaptureCommands(CLI::App& app, Runner& run);
void AddBsdfCommands(CLI::App& app, Runner& run);
void AddRenderCommands(CLI::App& app, Runner& run);
void AddSynthCommands(CLI::App& app, Runner& run);
void AddFitCommands(CLI::App& app, Runner& run);
/// export pbrt.
void AddExportCommands(CLI::App& app, Runner& run);
void AddEditCommands(CLI::App& app, Runner& run);
/// eval: held-out PSNR, SSIM and FLIP with noise floors.
void AddEvalCommands(CLI::App& app, Runner& run);
/// upload, submit, watch, jobs list, cancel, pause, resume, retry, logs, download, run.
void AddServiceCommands(CLI::App& app, Runner& run);

/// Prints a status to stderr as "groomlight: error: ..." and returns its exit code.
int ReportError(const absl::Status& status);

/// One line of JSON on stdout (--json output): invalid UTF-8 in names is replaced, never fatal.
void PrintJsonLine(const nlohmann::json& value);

}  // namespace groomlight::cli
