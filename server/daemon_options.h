// The daemon's settings that its parts read: the job runner's and the services' limits. Kept
// apart from them so that the flags (daemon_flags.h) compile without gRPC.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

namespace groomlight::server {

/// The Slurm executor's settings (--executor slurm).
struct SlurmOptions {
    std::string mpi = "pmix";  ///< srun --mpi: how the fit's ranks find each other
    std::string partition;  ///< for jobs whose FIT.json names none ("" = the cluster's default)
    double poll_s = 1;  ///< seconds between squeue queries of a running attempt
};

struct RunnerOptions {
    std::filesystem::path state_dir;
    std::string executor = "local";  ///< "local": child processes here; "slurm": sbatch jobs
    SlurmOptions slurm;
    int stage1_workers = 1, stage2_workers = 1;
    int threads_per_job = 0;  ///< 0 = every core
    int64_t fit_memory_mib = 0;  ///< address-space limit of each fit process; 0 = none
    int default_max_attempts = 3;
    int checkpoint_every = 10;  ///< stage-1 iterations between checkpoints (unless the config says)
    double progress_interval_s = 0.25;  ///< progress events are at most this frequent
};

struct Limits {
    int64_t max_message_bytes = 8 << 20;
    int64_t chunk_bytes = 1 << 20;
    int max_files_per_capture = 100000;
    int max_queued_jobs_per_principal = 100;
    int max_page_size = 100;
    double heartbeat_s = 15;
    /// Open WatchJob and StreamJobLog streams: each holds a server thread, and the pool of 256
    /// must keep room for everything else; past this they are RESOURCE_EXHAUSTED.
    int max_streams = 192;
    /// Admission: a job whose estimated peak memory (fit_estimate.h) passes this is refused.
    int64_t max_job_memory_mib = 0;  ///< 0 = the fit-process memory limit
    double max_job_core_hours = 240;  ///< estimated core time of one job; 0 = no limit
    int threads_per_job = 0;  ///< the runner's, to turn core time into wall time in messages
};

}  // namespace groomlight::server
