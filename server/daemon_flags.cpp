#include "server/daemon_flags.h"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <vector>

#include "core/base/strings.h"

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
    app.add_option("--executor", f.runner.executor,
                   "Where fits run: 'local' (child processes here) or 'slurm' (each attempt an sbatch job that "
                   "runs the fit with srun on FIT.json's resources: nodes, tasks, partition, time_limit; the "
                   "cluster must share --state-dir)")
        ->capture_default_str()
        ->check(CLI::IsMember({"local", "slurm"}));
    app.add_option("--slurm-mpi", f.runner.slurm.mpi, "srun --mpi type for a job's ranks (srun --mpi=list)")
        ->capture_default_str()
        ->check(CLI::IsMember({"pmix", "pmi2", "none"}));
    app.add_option("--slurm-partition", f.runner.slurm.partition,
                   "Partition for jobs whose FIT.json names none (default: the cluster's)");
    app.add_option("--slurm-poll-s", f.runner.slurm.poll_s, "Seconds between squeue queries of a running job")
        ->capture_default_str()
        ->check(CLI::Range(0.1, 600.0));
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
    app.add_option("--blob-gc-min-age-s", f.blob_gc_min_age_s,
                   "Garbage collection removes blobs no capture or job references once untouched this long "
                   "(longer than your slowest upload: a capture's blobs are unreferenced until it is created)")
        ->capture_default_str()
        ->check(CLI::Range(0.0, 1e9));
    app.add_option("--blob-gc-every-s", f.blob_gc_every_s,
                   "Seconds between garbage collections while serving (0: only on demand, `groomlight gc`)")
        ->capture_default_str()
        ->check(CLI::Range(0.0, 1e9));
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

namespace {

size_t EditDistance(const std::string& a, const std::string& b) {
    std::vector<size_t> row(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        size_t diagonal = row[0];
        row[0] = i;
        for (size_t j = 1; j <= b.size(); ++j) {
            const size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
            diagonal = up;
        }
    }
    return row[b.size()];
}

std::string Trim(const std::string& s) {
    const size_t b = s.find_first_not_of(" \t\r"), e = s.find_last_not_of(" \t\r");
    return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

}  // namespace

Status CheckConfigKeys(const CLI::App& app, std::istream& text, const std::string& name) {
    std::vector<std::string> keys;
    for (const CLI::Option* o : app.get_options())
        for (const std::string& l : o->get_lnames()) keys.push_back(l);
    std::string line;
    for (int n = 1; std::getline(text, line); ++n) {
        line = Trim(line);
        if (line.empty() || line[0] == '#' || line[0] == ';' || line[0] == '[') continue;
        const size_t eq = line.find('=');
        if (eq == std::string::npos)
            return absl::InvalidArgumentError(StrCat(name, " line ", n, ": expected 'key = value', got '", line, "'"));
        const std::string key = Trim(line.substr(0, eq));
        if (std::find(keys.begin(), keys.end(), key) != keys.end()) continue;
        std::string nearest;
        size_t best = 3;  // suggest only what is a typo or two away (or differs in '_' for '-')
        std::string dashed = key;
        std::replace(dashed.begin(), dashed.end(), '_', '-');
        for (const std::string& k : keys)
            if (size_t d = k == dashed ? 0 : EditDistance(key, k); d < best) best = d, nearest = k;
        return absl::InvalidArgumentError(StrCat(name, " line ", n, ": unknown key '", key, "'",
                                                 nearest.empty() ? "" : StrCat(" (did you mean '", nearest, "'?)"),
                                                 "; groomlightd --help lists the keys, without their dashes"));
    }
    return Status();
}

std::string ConfigFileArgument(int argc, const char* const* argv) {
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--config" && i + 1 < argc) return argv[i + 1];
        if (a.rfind("--config=", 0) == 0) return a.substr(9);
    }
    return "";
}

}  // namespace groomlight::server
