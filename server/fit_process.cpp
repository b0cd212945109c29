#include "server/fit_process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <tbb/global_control.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <mutex>
#include <optional>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/log.h"
#include "core/base/strings.h"
#include "core/parallel/communicator.h"
#include "core/pipeline/fit_job.h"
#include "server/command.h"

namespace groomlight::server {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kPipeFd = 3;  // the child's end of the report pipe

json SpecToJson(const FitAttemptSpec& s) {
    return {{"stage", s.stage},
            {"capture_dir", s.capture_dir.string()},
            {"out", s.out.string()},
            {"checkpoint", s.checkpoint.string()},
            {"config_json", s.config_json},
            {"resume", s.resume},
            {"checkpoint_every", s.checkpoint_every},
            {"threads", s.threads},
            {"memory_limit_mib", s.memory_limit_mib},
            {"events_file", s.events_file.string()},
            // A scheduler's child has no parent to check; the daemon's checks that it is its own.
            {"parent_pid", s.events_file.empty() ? int64_t(::getpid()) : int64_t(0)}};
}

StatusOr<FitAttemptSpec> SpecFromJson(const json& j) {
    FitAttemptSpec s;
    try {
        s.stage = j.at("stage");
        s.capture_dir = j.at("capture_dir").get<std::string>();
        s.out = j.at("out").get<std::string>();
        s.checkpoint = j.at("checkpoint").get<std::string>();
        s.config_json = j.at("config_json");
        s.resume = j.at("resume");
        s.checkpoint_every = j.at("checkpoint_every");
        s.threads = j.at("threads");
        s.memory_limit_mib = j.at("memory_limit_mib");
        s.events_file = j.value("events_file", "");
    } catch (const json::exception& e) { return absl::InvalidArgumentError(StrCat("fit-process spec: ", e.what())); }
    return s;
}

json ProgressToJson(const v1::Progress& p, bool force) {
    return {{"stage", p.stage()},
            {"iteration", p.iteration()},
            {"total", p.total_iterations()},
            {"loss", p.loss()},
            {"psnr", p.heldout_psnr_db()},
            {"elapsed", p.elapsed_s()},
            {"eta", p.eta_s()},
            {"force", force}};
}

// ---- the child ----

std::atomic<bool> g_interrupt{false};
extern "C" void OnTerminate(int) { g_interrupt = true; }

// One JSON object per line to the parent (the pipe or the events file); several fit threads may
// report. Under MPI only rank 0 reports, but any rank may say why it failed.
class ParentPipe {
public:
    ParentPipe(int fd, bool root) : fd_(fd), root_(root) {}
    void Send(const json& message) {
        if (root_) Write(message);
    }
    void SendError(const Status& status) {
        Write({{"error", {{"code", int(status.code())}, {"message", std::string(status.message())}}}});
    }
    void Log(const std::string& text) { Send({{"log", text}}); }

private:
    void Write(const json& message) {
        const std::string line = message.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
        std::lock_guard lock(mu_);
        size_t done = 0;
        while (fd_ >= 0 && done < line.size()) {
            ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) return;  // the parent is gone; the death signal follows
            done += size_t(n);
        }
    }

    std::mutex mu_;
    int fd_;
    bool root_;
};

std::string Ranks(const parallel::Communicator& comm) {
    return comm.size() > 1 ? StrCat(" on ", comm.size(), " MPI ranks") : "";
}

Status RunStage1InChild(const FitAttemptSpec& spec, const capture::Capture& cap, pipeline::FitConfig& config,
                        ParentPipe& pipe) {
    stage1::Stage1Options& o = config.stage1;
    o.checkpoint = spec.checkpoint;
    if (o.checkpoint_every == 0) o.checkpoint_every = spec.checkpoint_every;
    stage1::Stage1Control control;
    control.cancel = &g_interrupt;
    control.resume = spec.resume;
    control.comm = &parallel::WorldCommunicator();
    control.progress = [&](const stage1::Stage1Progress& p) {
        v1::Progress m = MakeProgress(p.phase.empty() ? "stage 1" : StrCat("stage 1, ", p.phase), p.iteration, p.total,
                                      p.loss, p.heldout_psnr_db, p.elapsed_s, p.eta_s);
        pipe.Send({{"progress", ProgressToJson(m, p.iteration == p.total || p.heldout_psnr_db != 0)}});
    };
    // A copy per checkpoint: the fit overwrites its file while the parent stores the last one.
    control.checkpointed = [&](int iteration) {
        fs::path copy = spec.checkpoint;
        copy += StrCat(".", iteration);
        std::error_code ec;
        fs::copy_file(o.checkpoint, copy, fs::copy_options::overwrite_existing, ec);
        if (ec) return pipe.Log(StrCat("checkpoint of iteration ", iteration, " not copied: ", ec.message()));
        pipe.Send({{"checkpoint", {{"iteration", iteration}, {"file", copy.string()}}}});
    };
    GROOMLIGHT_ASSIGN_OR_RETURN(stage1::Stage1Result r,
                                pipeline::RunStage1Job(cap, config, spec.out, "groomlightd", control));
    pipe.Log(StrCat("stage 1 done: ", r.iterations_run, " iterations (resumed from ", r.resumed_from, "), held-out ",
                    r.heldout_psnr_db, " dB, ", r.seconds, " s", Ranks(*control.comm)));
    return Status();
}

Status RunStage2InChild(const FitAttemptSpec& spec, const capture::Capture& cap, pipeline::FitConfig& config,
                        ParentPipe& pipe) {
    config.stage2.checkpoint = spec.checkpoint;
    stage2::Stage2Control control;
    control.cancel = &g_interrupt;
    control.comm = &parallel::WorldCommunicator();
    control.resume = true;  // the candidates of an interrupted attempt are not solved again
    control.progress = [&](const stage2::Stage2Progress& p) {
        v1::Progress m =
            MakeProgress("stage 2: " + p.phase, p.step, p.total, p.loss, p.heldout_psnr_db, p.elapsed_s, p.eta_s);
        pipe.Send({{"progress", ProgressToJson(m, p.step == p.total)}});
    };
    GROOMLIGHT_ASSIGN_OR_RETURN(stage2::Stage2Result r, pipeline::RunStage2Job(cap, config, spec.out, control));
    pipe.Log(StrCat("stage 2 done: ", r.model.config().ToString(), ", held-out ", r.heldout_psnr_stage1_db, " -> ",
                    r.heldout_psnr_db, " dB, ", r.seconds, " s", Ranks(*control.comm)));
    return Status();
}

Status RunInChild(const FitAttemptSpec& spec, ParentPipe& pipe) {
    pipeline::FitConfig config;
    if (!spec.config_json.empty())
        GROOMLIGHT_RETURN_IF_ERROR(pipeline::ApplyFitConfigText(spec.config_json, "spec.config_json", config));
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Capture cap, capture::LoadCapture(spec.capture_dir));
    return spec.stage == 1 ? RunStage1InChild(spec, cap, config, pipe) : RunStage2InChild(spec, cap, config, pipe);
}

// ---- the parent ----

StatusOr<pid_t> SpawnChild(const fs::path& spec_file, int report_fd) {
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (ec) return absl::InternalError(StrCat("fit process: cannot find groomlightd itself: ", ec.message()));
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, report_fd, kPipeFd);
    auto pid = SpawnWithDefaultSignals({exe.string(), "fit-process", spec_file.string()}, &fa);
    posix_spawn_file_actions_destroy(&fa);
    if (!pid.ok()) return absl::ResourceExhaustedError(StrCat("fit process: ", pid.status().message()));
    return pid;
}

// Reads reports until the child closes its pipe; interrupts it on request (SIGTERM, then SIGKILL).
bool PumpReports(int fd, pid_t pid, AttemptReports& reports, const std::atomic<bool>& interrupt, double grace_s) {
    using Clock = std::chrono::steady_clock;
    bool terminated = false;
    Clock::time_point asked;
    char buf[4096];
    while (true) {
        pollfd p{fd, POLLIN, 0};
        int ready = ::poll(&p, 1, 200);
        if (interrupt && !terminated) {
            ::kill(pid, SIGTERM);
            terminated = true;
            asked = Clock::now();
        }
        if (terminated && std::chrono::duration<double>(Clock::now() - asked).count() > grace_s) ::kill(pid, SIGKILL);
        if (ready <= 0) continue;
        ssize_t n = ::read(fd, buf, sizeof buf);
        if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
        if (n <= 0) return terminated;
        reports.Feed(buf, size_t(n));
    }
}

// The attempt's result from how the child ended and what it reported.
Status Outcome(int wait_status, bool interrupted, const AttemptReports& reports) {
    if (WIFSIGNALED(wait_status)) {
        const int sig = WTERMSIG(wait_status);
        if (interrupted) return absl::CancelledError("interrupted");
        return absl::InternalError(StrCat("the fit process was killed by signal ", sig, " (", strsignal(sig), ")",
                                          sig == SIGKILL ? "; out of memory?" : ""));
    }
    const int code = WIFEXITED(wait_status) ? WEXITSTATUS(wait_status) : -1;
    if (code == 0) return Status();
    if (reports.error()) return *reports.error();
    return absl::InternalError(StrCat("the fit process exited with code ", code, " without saying why"));
}

}  // namespace

void AttemptReports::Feed(const char* data, size_t n) {
    buffer_.append(data, n);
    for (size_t eol; (eol = buffer_.find('\n')) != std::string::npos; buffer_.erase(0, eol + 1))
        Dispatch(std::string_view(buffer_).substr(0, eol));
}

void AttemptReports::Dispatch(std::string_view line) {
    json j = json::parse(line, nullptr, false);
    if (!j.is_object()) return events_.log(StrCat("fit process: unreadable report: ", line.substr(0, 200)));
    if (j.contains("progress")) {
        const json& p = j["progress"];
        events_.progress(
            MakeProgress(p.value("stage", ""), p.value("iteration", 0), p.value("total", 0), p.value("loss", 0.0),
                         p.value("psnr", 0.0), p.value("elapsed", 0.0), p.value("eta", 0.0)),
            p.value("force", false));
    } else if (j.contains("checkpoint")) {
        const json& c = j["checkpoint"];
        events_.checkpoint(c.value("file", ""), c.value("iteration", 0));
    } else if (j.contains("log")) {
        events_.log(j["log"].is_string() ? j["log"].get<std::string>() : j["log"].dump());
    } else if (j.contains("error") && !error_) {  // the first error is the cause; an abort's echoes follow it
        const json& e = j["error"];
        error_ = Status(absl::StatusCode(e.value("code", int(absl::StatusCode::kInternal))), e.value("message", ""));
    }
}

Status WriteAttemptSpec(const FitAttemptSpec& spec, const fs::path& file) {
    const std::string text = SpecToJson(spec).dump();
    return WriteFileBytesAtomically(file, text.data(), text.size());
}

v1::Progress MakeProgress(const std::string& stage, int step, int total, double loss, double psnr, double elapsed,
                          double eta) {
    v1::Progress p;
    p.set_stage(stage);
    p.set_iteration(step);
    p.set_total_iterations(total);
    p.set_loss(loss);
    p.set_heldout_psnr_db(psnr);
    p.set_elapsed_s(elapsed);
    p.set_eta_s(eta);
    return p;
}

Status RunFitAttempt(const FitAttemptSpec& spec, const FitAttemptEvents& events, const std::atomic<bool>& interrupt,
                     double grace_s) {
    fs::path spec_file = spec.out;
    spec_file += ".attempt.json";
    GROOMLIGHT_RETURN_IF_ERROR(WriteAttemptSpec(spec, spec_file));
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0)
        return absl::ResourceExhaustedError(StrCat("fit process: pipe: ", std::strerror(errno)));
    auto pid = SpawnChild(spec_file, fds[1]);
    ::close(fds[1]);
    if (!pid.ok()) {
        ::close(fds[0]);
        return pid.status();
    }
    AttemptReports reports(events);
    const bool interrupted = PumpReports(fds[0], *pid, reports, interrupt, grace_s);
    ::close(fds[0]);
    int wait_status = 0;
    while (::waitpid(*pid, &wait_status, 0) < 0 && errno == EINTR) {}
    return Outcome(wait_status, interrupted, reports);
}

namespace {

// The spec, if it is one this process may run: the daemon's child checks that its parent wrote it.
std::optional<FitAttemptSpec> ReadSpecForThisProcess(const fs::path& spec_file) {
    auto bytes = ReadFileBytes(spec_file, uint64_t{1} << 20);
    json j = bytes.ok() ? json::parse(bytes->begin(), bytes->end(), nullptr, false) : json();
    if (!j.is_object()) return std::nullopt;
    const int64_t parent = j.value("parent_pid", int64_t(-1));
    if (parent != 0 && parent != int64_t(::getppid())) return std::nullopt;
    if (parent != 0) ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlive the daemon
    auto spec = SpecFromJson(j);
    return spec.ok() ? std::optional(*spec) : std::nullopt;
}

// Rank 0 stops on SIGTERM at its next iteration and ends the others (MPI_Abort): ranks that each
// stopped when their own signal came would wait forever in a sum the others left.
void HandleTerminate(bool root) {
    struct sigaction sa {};
    sa.sa_handler = root ? OnTerminate : SIG_IGN;
    sigaction(SIGTERM, &sa, nullptr);
}

Status RunGuarded(const FitAttemptSpec& spec, ParentPipe& pipe) {
    try {
        return RunInChild(spec, pipe);
    } catch (const std::bad_alloc&) {
        return absl::ResourceExhaustedError(StrCat("out of memory: the fit needs more than the daemon's limit of ",
                                                   spec.memory_limit_mib, " MiB (--fit-memory-mib)"));
    }
}

}  // namespace

int FitProcessMain(const fs::path& spec_file) {
    InitLogging("warn");
    std::optional<FitAttemptSpec> spec = ReadSpecForThisProcess(spec_file);
    if (!spec) return 3;
    const parallel::Communicator& comm = parallel::WorldCommunicator();
    HandleTerminate(comm.is_root());
    if (spec->memory_limit_mib > 0) {
        rlimit limit{rlim_t(spec->memory_limit_mib) << 20, rlim_t(spec->memory_limit_mib) << 20};
        setrlimit(RLIMIT_AS, &limit);
    }
    tbb::global_control threads(tbb::global_control::max_allowed_parallelism, parallel::ThreadsPerRank(spec->threads));
    const int fd = spec->events_file.empty()
        ? kPipeFd
        : ::open(spec->events_file.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
    ParentPipe pipe(fd, comm.is_root());
    Status status = RunGuarded(*spec, pipe);
    if (!status.ok()) pipe.SendError(status);
    if (!status.ok() && comm.size() > 1) comm.Abort(1);
    parallel::FinishParallel();
    return status.ok() ? 0 : 1;
}

}  // namespace groomlight::server
