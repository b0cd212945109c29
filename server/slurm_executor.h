// The Slurm executor: one fit attempt as a Slurm batch job. Its script runs
// `groomlightd fit-process` with srun over the job's nodes and tasks (one MPI rank per task),
// on the daemon's state directory, which the cluster must share. The child appends its reports
// to an events file there; the daemon tails it (the same events as a local attempt) and follows
// the job with squeue. Interrupting the attempt is scancel; a job that Slurm ends for its node
// (NODE_FAIL, PREEMPTED, BOOT_FAIL) is UNAVAILABLE, which the runner retries from the last
// checkpoint.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <string>

#include "core/base/status.h"
#include "core/pipeline/fit_config.h"
#include "server/daemon_options.h"
#include "server/fit_process.h"

namespace groomlight::server {

struct SlurmAttempt {
    std::string job_name;  ///< "groomlight-7": how squeue shows it
    pipeline::ClusterResources resources;
    std::filesystem::path work_dir;  ///< the job's folder on the shared state directory
    /// An earlier attempt's Slurm job (a daemon restart left it); it is ended first.
    std::string previous_job_id;
    std::function<void(const std::string& slurm_job_id)> submitted;
};

/// Submits the attempt with sbatch and follows it to its end; returns as RunFitAttempt does.
Status RunFitAttemptOnSlurm(FitAttemptSpec spec, const SlurmAttempt& attempt, const SlurmOptions& options,
                            const FitAttemptEvents& events, const std::atomic<bool>& interrupt);

/// Fails, naming what is missing, unless sbatch, squeue and scancel answer (at daemon start).
Status CheckSlurmReachable();

}  // namespace groomlight::server
