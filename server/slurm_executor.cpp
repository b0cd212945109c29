#include "server/slurm_executor.h"

#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <set>
#include <thread>
#include <vector>

#include "core/base/binary_reader.h"
#include "core/base/strings.h"
#include "server/command.h"

namespace groomlight::server {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

constexpr double kSlurmCommandTimeout_s = 60;
constexpr double kLostContactLimit_s = 300;  // squeue failing this long: the attempt is given up

std::string ShellQuoted(const std::string& s) {
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return out + "'";
}

// One srun step: every task runs the fit process on the same spec (one MPI rank each).
Status WriteBatchScript(const fs::path& script, const fs::path& spec_file, const SlurmOptions& o) {
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (ec) return absl::InternalError(StrCat("slurm: cannot find groomlightd itself: ", ec.message()));
    const std::string text = StrCat("#!/bin/sh\n# Written by groomlightd: one fit attempt, one srun step.\n",
                                    "exec srun --kill-on-bad-exit=1 --mpi=", ShellQuoted(o.mpi), " ",
                                    ShellQuoted(exe.string()), " fit-process ", ShellQuoted(spec_file.string()), "\n");
    return WriteFileBytesAtomically(script, text.data(), text.size());
}

std::vector<std::string> SbatchArguments(const SlurmAttempt& a, const SlurmOptions& o, const fs::path& script) {
    const pipeline::ClusterResources& r = a.resources;
    // No Slurm requeue: the batch would start again from its first iteration; the daemon
    // submits a new job from the stored checkpoint instead.
    std::vector<std::string> argv = {"sbatch",
                                     "--parsable",
                                     "--no-requeue",
                                     "--job-name=" + a.job_name,
                                     "--output=" + (a.work_dir / "slurm-%j.log").string(),
                                     "--chdir=" + a.work_dir.string(),
                                     StrCat("--nodes=", r.nodes),
                                     StrCat("--ntasks=", r.tasks)};
    const std::string partition = r.partition.empty() ? o.partition : r.partition;
    if (!partition.empty()) argv.push_back("--partition=" + partition);
    if (!r.time_limit.empty()) argv.push_back("--time=" + r.time_limit);
    argv.push_back(script.string());
    return argv;
}

StatusOr<std::string> Submit(const std::vector<std::string>& argv) {
    GROOMLIGHT_ASSIGN_OR_RETURN(CommandOutput out, RunCommand(argv, kSlurmCommandTimeout_s));
    // A refused job (bad partition, too many nodes) fails the same way every time.
    if (out.exit_code != 0) return absl::FailedPreconditionError(DescribeFailure(argv, out));
    const std::string id = out.out.substr(0, out.out.find_first_of(";\n"));
    if (id.empty() || id.find_first_not_of("0123456789") != std::string::npos)
        return absl::InternalError(StrCat("sbatch printed '", out.out.substr(0, 80), "', not a job id"));
    return id;
}

struct JobState {
    std::string state, reason;  ///< "" when slurmctld no longer knows the job
};

StatusOr<JobState> Query(const std::string& id) {
    const std::vector<std::string> argv = {"squeue", "--noheader", "--states=all", "--jobs=" + id, "--format=%T|%r"};
    GROOMLIGHT_ASSIGN_OR_RETURN(CommandOutput out, RunCommand(argv, kSlurmCommandTimeout_s));
    // squeue exits 1 for a job id slurmctld has purged (past MinJobAge).
    if (out.exit_code != 0 && out.err.find("Invalid job id") != std::string::npos) return JobState{};
    if (out.exit_code != 0) return absl::UnavailableError(DescribeFailure(argv, out));
    const std::string line = out.out.substr(0, out.out.find('\n'));
    const size_t bar = line.find('|');
    return JobState{line.substr(0, bar), bar == std::string::npos ? "" : line.substr(bar + 1)};
}

bool Active(const std::string& state) {
    static const std::set<std::string> active = {
        "PENDING",   "RUNNING",   "CONFIGURING", "COMPLETING",   "SUSPENDED",   "REQUEUED",     "RESIZING",
        "SIGNALING", "STAGE_OUT", "STOPPED",     "REQUEUE_HOLD", "REQUEUE_FED", "RESV_DEL_HOLD"};
    return active.count(state) > 0;
}

Status Cancel(const std::string& id) {
    const std::vector<std::string> argv = {"scancel", id};
    GROOMLIGHT_ASSIGN_OR_RETURN(CommandOutput out, RunCommand(argv, kSlurmCommandTimeout_s));
    return out.exit_code == 0 ? Status() : absl::UnavailableError(DescribeFailure(argv, out));
}

// The reports the child has appended since the last read.
class EventsTail {
public:
    explicit EventsTail(fs::path path) : path_(std::move(path)) {}
    void Read(AttemptReports& reports) {
        int fd = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd < 0) return;  // not started yet
        char buf[8192];
        for (ssize_t n; (n = ::pread(fd, buf, sizeof buf, offset_)) > 0; offset_ += n) reports.Feed(buf, size_t(n));
        ::close(fd);
    }

private:
    fs::path path_;
    off_t offset_ = 0;
};

// A job a daemon restart left running must end before its attempt's files are reused.
Status EndPrevious(const std::string& id, const FitAttemptEvents& events) {
    if (id.empty()) return Status();
    auto st = Query(id);
    if (!st.ok() || !Active(st->state)) return Status();
    events.log(StrCat("Slurm job ", id, " of an earlier attempt is ", st->state, ": scancel"));
    GROOMLIGHT_RETURN_IF_ERROR(Cancel(id));
    for (auto t0 = Clock::now(); Clock::now() - t0 < std::chrono::seconds(300);) {
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        st = Query(id);
        if (st.ok() && !Active(st->state)) return Status();
    }
    return absl::UnavailableError(StrCat("Slurm job ", id, " of an earlier attempt does not end"));
}

// The last lines of the job's output (srun's own errors land there).
void LogJobOutput(const fs::path& file, const FitAttemptEvents& events) {
    std::ifstream in(file);
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    const size_t from = lines.size() > 20 ? lines.size() - 20 : 0;
    for (size_t i = from; i < lines.size(); ++i) events.log("slurm: " + lines[i]);
}

// The attempt's result from the job's end state and what the child reported.
Status Outcome(const std::string& id, const JobState& end, bool interrupted, const AttemptReports& reports) {
    const std::string what = StrCat("Slurm job ", id, " ended ", end.state.empty() ? "(purged)" : end.state);
    if (end.state == "COMPLETED") return Status();  // it finished before the cancel reached it
    if (interrupted) return absl::CancelledError("interrupted");
    if (end.state == "NODE_FAIL" || end.state == "PREEMPTED" || end.state == "BOOT_FAIL")
        return absl::UnavailableError(StrCat(what, " (", end.reason, "); submitted again from the last checkpoint"));
    if (end.state == "TIMEOUT" || end.state == "DEADLINE")
        return absl::DeadlineExceededError(StrCat(what, ": its time limit; the next attempt resumes"));
    if (end.state == "OUT_OF_MEMORY") return absl::ResourceExhaustedError(StrCat(what, ": out of memory"));
    if (end.state == "CANCELLED")
        return absl::FailedPreconditionError(StrCat(what, ": cancelled outside groomlightd (scancel)"));
    if (reports.error()) return *reports.error();
    return absl::InternalError(StrCat(what, " without saying why; see its log"));
}

// Follows the job to its end: tails the events file, polls squeue, cancels on interrupt.
StatusOr<JobState> Follow(const std::string& id, EventsTail& tail, AttemptReports& reports, const SlurmOptions& o,
                          const FitAttemptEvents& events, const std::atomic<bool>& interrupt, bool& interrupted) {
    JobState last;
    auto last_query = Clock::now() - std::chrono::hours(1), last_contact = Clock::now();
    while (true) {
        tail.Read(reports);
        if (interrupt && !interrupted) {
            interrupted = true;
            Status c = Cancel(id);
            events.log(c.ok() ? StrCat("scancel ", id) : StrCat("scancel ", id, " failed: ", c.message()));
        }
        if (Clock::now() - last_query >= std::chrono::duration<double>(o.poll_s)) {
            last_query = Clock::now();
            auto st = Query(id);
            if (st.ok()) {
                last_contact = Clock::now();
                if (st->state != last.state)
                    events.log(StrCat("Slurm job ", id, ": ", st->state, " (", st->reason, ")"));
                last = *st;
                if (!Active(last.state)) break;
            } else if (Clock::now() - last_contact > std::chrono::duration<double>(kLostContactLimit_s)) {
                return absl::UnavailableError(StrCat("lost contact with Slurm: ", st.status().message()));
            }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    tail.Read(reports);  // what the child wrote last
    return last;
}

}  // namespace

Status RunFitAttemptOnSlurm(FitAttemptSpec spec, const SlurmAttempt& attempt, const SlurmOptions& options,
                            const FitAttemptEvents& events, const std::atomic<bool>& interrupt) {
    GROOMLIGHT_RETURN_IF_ERROR(EndPrevious(attempt.previous_job_id, events));
    fs::path spec_file = spec.out, script = spec.out;
    spec_file += ".attempt.json";
    script += ".sbatch";
    spec.events_file = spec.out;
    spec.events_file += ".events.jsonl";
    std::error_code ec;
    fs::remove(spec.events_file, ec);
    GROOMLIGHT_RETURN_IF_ERROR(WriteAttemptSpec(spec, spec_file));
    GROOMLIGHT_RETURN_IF_ERROR(WriteBatchScript(script, spec_file, options));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string id, Submit(SbatchArguments(attempt, options, script)));
    const pipeline::ClusterResources& r = attempt.resources;
    events.log(StrCat("submitted to Slurm as job ", id, " (", r.nodes, r.nodes == 1 ? " node, " : " nodes, ", r.tasks,
                      r.tasks == 1 ? " task)" : " tasks)"));
    if (attempt.submitted) attempt.submitted(id);
    EventsTail tail(spec.events_file);
    AttemptReports reports(events);
    bool interrupted = false;
    GROOMLIGHT_ASSIGN_OR_RETURN(JobState end, Follow(id, tail, reports, options, events, interrupt, interrupted));
    if (end.state != "COMPLETED" && !interrupted) LogJobOutput(attempt.work_dir / StrCat("slurm-", id, ".log"), events);
    return Outcome(id, end, interrupted, reports);
}

Status CheckSlurmReachable() {
    for (const char* tool : {"sbatch", "squeue", "scancel"}) {
        auto out = RunCommand({tool, "--version"}, kSlurmCommandTimeout_s);
        if (!out.ok() || out->exit_code != 0)
            return absl::FailedPreconditionError(
                StrCat("--executor slurm: '", tool, " --version' does not run (",
                       out.ok() ? DescribeFailure({tool}, *out) : out.status().message(),
                       "); install Slurm's client commands (Debian: slurm-client)"));
    }
    const std::vector<std::string> argv = {"squeue", "--noheader", "--format=%i"};
    auto out = RunCommand(argv, kSlurmCommandTimeout_s);
    if (!out.ok() || out->exit_code != 0)
        return absl::FailedPreconditionError(StrCat("--executor slurm: squeue cannot reach slurmctld (",
                                                    out.ok() ? DescribeFailure(argv, *out) : out.status().message(),
                                                    "); is SLURM_CONF set?"));
    return Status();
}

}  // namespace groomlight::server
