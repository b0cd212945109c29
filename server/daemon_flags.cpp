#include "server/daemon_flags.h"

#include <CLI/CLI.hpp>

namespace groomlight::server {

void AddDaemonFlags(CLI::App& app, DaemonFlags& f) {
    app.set_config("--config", "", "TOML or INI file with any of these flags (key = value)");
    app.add_option("--listen", f.listen, "Address to serve on (host:port; port 0 picks a free one)")
        ->capture_default_str();
    app.add_option("--state-dir", f.state_dir, "State directory: jobs.sqlite, cas/, captures/, jobs/ (created)")
        ->required();
    app.add_option("--port-file", f.port_file, "Write the bound port here once serving (for --listen HOST:0)");
    app.add_option("--stage1-workers", f.runner.stage1_workers, "Concurrent stage-1 fits")
        ->capture_default_str()
        ->check(CLI::Range(0, 256));
    app.add_option("--stage2-workers", f.runner.stage2_workers, "Concurrent stage-2 fits")
        ->capture_default_str()
        ->check(CLI::Range(0, 256));
    app.add_option("--threads-per-job", f.runner.threads_per_job,
                   "Threads per fit (0 = all cores; results do not depend on it)")
        ->capture_default_str()
        ->check(CLI::Range(0, 1024));
    app.add_option("--checkpoint-every", f.runner.checkpoint_every,
                   "Stage-1 iterations between checkpoints (unless the job's config sets it)")
        ->capture_default_str()
        ->check(CLI::Range(1, 100000));
    app.add_option("--max-blob-mib", f.max_blob_mib, "Largest blob accepted")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{1}, int64_t{1} << 30));
    app.add_option("--fit-memory-mib", f.runner.fit_memory_mib,
                   "Address-space limit of each fit process in MiB (0 = the machine's physical memory); a fit "
                   "past it fails its attempt, never the daemon")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{0}, int64_t{1} << 40));
    app.add_option("--max-job-memory-mib", f.limits.max_job_memory_mib,
                   "Refuse a job (RESOURCE_EXHAUSTED, with the estimate) whose estimated peak memory passes this "
                   "(0 = the --fit-memory-mib limit)")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{0}, int64_t{1} << 40));
    app.add_option("--max-job-core-hours", f.limits.max_job_core_hours,
                   "Refuse a job whose estimated time on one core passes this many hours (0 = no limit)")
        ->capture_default_str()
        ->check(CLI::Range(0.0, 1e6));
    app.add_option("--max-queued-jobs", f.limits.max_queued_jobs_per_principal, "Queued jobs per principal")
        ->capture_default_str()
        ->check(CLI::Range(1, 1000000));
    app.add_option("--max-streams", f.limits.max_streams,
                   "Open watch and log streams at once (each holds one of the 256 server threads); past it they "
                   "are RESOURCE_EXHAUSTED")
        ->capture_default_str()
        ->check(CLI::Range(1, 240));
    app.add_option("--heartbeat-s", f.limits.heartbeat_s, "Seconds between heartbeats on quiet Watch streams")
        ->capture_default_str()
        ->check(CLI::Range(0.1, 3600.0));
    app.add_option("--drain-timeout-s", f.drain_timeout_s, "On SIGTERM, how long running fits get to stop before exit")
        ->capture_default_str()
        ->check(CLI::Range(0.0, 86400.0));
    app.add_option("--partial-upload-max-age-s", f.partial_upload_max_age_s,
                   "An unfinished upload untouched this long is removed (at start and while serving)")
        ->capture_default_str()
        ->check(CLI::Range(1.0, 1e8));
    app.add_option("--min-free-mib", f.min_free_mib,
                   "Free space the state disk needs at start; with less the daemon serves read-only (reads, "
                   "watches, downloads) and says so")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{0}, int64_t{1} << 30));
    app.add_option("--tokens", f.tokens,
                   "Tokens file: 'TOKEN PRINCIPAL' per line. Required unless listening on loopback");
    app.add_option("--tls-cert", f.tls_cert, "PEM certificate chain (enables TLS, with --tls-key)");
    app.add_option("--tls-key", f.tls_key, "PEM private key");
    app.add_option("--log-level", f.log_level, "trace, debug, info, warn, error or off")
        ->capture_default_str()
        ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
}

}  // namespace groomlight::server
