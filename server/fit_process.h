// The boundary around one fit attempt. The daemon runs each attempt in a child process
// (`groomlightd fit-process SPEC`) under a memory limit, so that a crash, a runaway allocation or
// a hang in the core ends that attempt and never the daemon. The child reports progress,
// checkpoints and log lines on a pipe (file descriptor 3), or in an events file when a scheduler
// started it, one JSON object per line; the parent turns them into job events and stores the
// checkpoints.
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string_view>
#include <string>

#include "core/base/status.h"
#include "groomlight/v1/jobs.pb.h"

namespace groomlight::server {

struct FitAttemptSpec {
    int stage = 1;
    std::filesystem::path capture_dir;  ///< a materialised capture
    std::filesystem::path out;  ///< the bundle folder (stage 2: holding the stage-1 bundle)
    std::filesystem::path checkpoint;  ///< the stage's checkpoint file
    std::string config_json;  ///< FIT.json text ("" = defaults)
    bool resume = false;  ///< continue from `checkpoint`
    int checkpoint_every = 10;  ///< stage 1, unless the configuration says
    int threads = 0;  ///< 0 = every core
    int64_t memory_limit_mib = 0;  ///< address-space limit of the child; 0 = none
    /// Where a scheduler runs the child (not the daemon's own child): its reports are appended
    /// to this file instead of the pipe, by rank 0 (errors by any rank).
    std::filesystem::path events_file;
};

struct FitAttemptEvents {
    std::function<void(const v1::Progress&, bool force)> progress;
    /// A stage-1 checkpoint: `file` is a copy the parent owns (and removes once stored).
    std::function<void(const std::filesystem::path& file, int iteration)> checkpoint;
    std::function<void(const std::string& line)> log;
};

/// The child's reports as they arrive, turned into `events`; its error once it has said one.
class AttemptReports {
public:
    explicit AttemptReports(const FitAttemptEvents& events) : events_(events) {}
    void Feed(const char* data, size_t n);
    const std::optional<Status>& error() const { return error_; }

private:
    void Dispatch(std::string_view line);

    const FitAttemptEvents& events_;
    std::string buffer_;
    std::optional<Status> error_;
};

/// Writes the spec file that `groomlightd fit-process` reads.
Status WriteAttemptSpec(const FitAttemptSpec& spec, const std::filesystem::path& file);

/// Runs the attempt in a child process and waits for it. While `interrupt` is set the child is
/// asked to stop at its next iteration (SIGTERM), and killed after `grace_s`. Returns the child's
/// own error, CANCELLED when interrupted, or INTERNAL naming the signal that killed it.
Status RunFitAttempt(const FitAttemptSpec& spec, const FitAttemptEvents& events, const std::atomic<bool>& interrupt,
                     double grace_s = 30);

/// The child's side: reads the spec file and runs the stage; returns the process exit code.
int FitProcessMain(const std::filesystem::path& spec_file);

/// The progress message of a stage step (shared by both stages' reports).
v1::Progress MakeProgress(const std::string& stage, int step, int total, double loss, double psnr, double elapsed,
                          double eta);

}  // namespace groomlight::server
