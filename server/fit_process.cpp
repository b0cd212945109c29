#include "server/fit_process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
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
#include "core/pipeline/fit_job.h"

extern char** environ;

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
            {"parent_pid", int64_t(::getpid())}};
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

// One JSON object per line to the parent; several fit threads may report.
class ParentPipe {
public:
    void Send(const json& message) {
        const std::string line = message.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
        std::lock_guard lock(mu_);
        size_t done = 0;
        while (done < line.size()) {
            ssize_t n = ::write(kPipeFd, line.data() + done, line.size() - done);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) return;  // the parent is gone; the death signal follows
            done += size_t(n);
        }
    }
    void Log(const std::string& text) { Send({{"log", text}}); }

private:
    std::mutex mu_;
};

Status RunStage1InChild(const FitAttemptSpec& spec, const capture::Capture& cap, pipeline::FitConfig& config,
                        ParentPipe& pipe) {
    stage1::Stage1Options& o = config.stage1;
    o.checkpoint = spec.checkpoint;
    if (o.checkpoint_every == 0) o.checkpoint_every = spec.checkpoint_every;
    stage1::Stage1Control control;
    control.cancel = &g_interrupt;
    control.resume = spec.resume;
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
                    r.heldout_psnr_db, " dB, ", r.seconds, " s"));
    return Status();
}

Status RunStage2InChild(const FitAttemptSpec& spec, const capture::Capture& cap, pipeline::FitConfig& config,
                        ParentPipe& pipe) {
    config.stage2.checkpoint = spec.checkpoint;
    stage2::Stage2Control control;
    control.cancel = &g_interrupt;
    control.resume = true;  // the candidates of an interrupted attempt are not solved again
    control.progress = [&](const stage2::Stage2Progress& p) {
        v1::Progress m =
            MakeProgress("stage 2: " + p.phase, p.step, p.total, p.loss, p.heldout_psnr_db, p.elapsed_s, p.eta_s);
        pipe.Send({{"progress", ProgressToJson(m, p.step == p.total)}});
    };
    GROOMLIGHT_ASSIGN_OR_RETURN(stage2::Stage2Result r, pipeline::RunStage2Job(cap, config, spec.out, control));
    pipe.Log(StrCat("stage 2 done: ", r.model.config().ToString(), ", held-out ", r.heldout_psnr_stage1_db, " -> ",
                    r.heldout_psnr_db, " dB, ", r.seconds, " s"));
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

// What the child said on its pipe: events as they come, its error at the end.
class ChildReports {
public:
    explicit ChildReports(const FitAttemptEvents& events) : events_(events) {}
    void Feed(const char* data, size_t n) {
        buffer_.append(data, n);
        for (size_t eol; (eol = buffer_.find('\n')) != std::string::npos; buffer_.erase(0, eol + 1))
            Dispatch(std::string_view(buffer_).substr(0, eol));
    }
    const std::optional<Status>& error() const { return error_; }

private:
    void Dispatch(std::string_view line) {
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
        } else if (j.contains("error")) {
            const json& e = j["error"];
            error_ =
                Status(absl::StatusCode(e.value("code", int(absl::StatusCode::kInternal))), e.value("message", ""));
        }
    }

    const FitAttemptEvents& events_;
    std::string buffer_;
    std::optional<Status> error_;
};

StatusOr<pid_t> SpawnChild(const fs::path& spec_file, int report_fd) {
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (ec) return absl::InternalError(StrCat("fit process: cannot find groomlightd itself: ", ec.message()));
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, report_fd, kPipeFd);
    // The daemon blocks SIGTERM for its signal thread: the child must get it, with default actions.
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    sigset_t none, defaults;
    sigemptyset(&none);
    sigemptyset(&defaults);
    for (int sig : {SIGTERM, SIGINT, SIGPIPE}) sigaddset(&defaults, sig);
    posix_spawnattr_setsigmask(&attr, &none);
    posix_spawnattr_setsigdefault(&attr, &defaults);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    std::string exe_s = exe.string(), mode = "fit-process", spec_s = spec_file.string();
    char* argv[] = {exe_s.data(), mode.data(), spec_s.data(), nullptr};
    pid_t pid = 0;
    int rc = posix_spawn(&pid, exe_s.c_str(), &fa, &attr, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&attr);
    if (rc != 0) return absl::ResourceExhaustedError(StrCat("fit process: cannot start: ", std::strerror(rc)));
    return pid;
}

// Reads reports until the child closes its pipe; interrupts it on request (SIGTERM, then SIGKILL).
bool PumpReports(int fd, pid_t pid, ChildReports& reports, const std::atomic<bool>& interrupt, double grace_s) {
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
Status Outcome(int wait_status, bool interrupted, const ChildReports& reports) {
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
    const std::string text = SpecToJson(spec).dump();
    GROOMLIGHT_RETURN_IF_ERROR(WriteFileBytesAtomically(spec_file, text.data(), text.size()));
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0)
        return absl::ResourceExhaustedError(StrCat("fit process: pipe: ", std::strerror(errno)));
    auto pid = SpawnChild(spec_file, fds[1]);
    ::close(fds[1]);
    if (!pid.ok()) {
        ::close(fds[0]);
        return pid.status();
    }
    ChildReports reports(events);
    const bool interrupted = PumpReports(fds[0], *pid, reports, interrupt, grace_s);
    ::close(fds[0]);
    int wait_status = 0;
    while (::waitpid(*pid, &wait_status, 0) < 0 && errno == EINTR) {}
    return Outcome(wait_status, interrupted, reports);
}

int FitProcessMain(const fs::path& spec_file) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlive the daemon
    InitLogging("warn");
    auto bytes = ReadFileBytes(spec_file, uint64_t{1} << 20);
    json j = bytes.ok() ? json::parse(bytes->begin(), bytes->end(), nullptr, false) : json();
    if (!j.is_object() || j.value("parent_pid", int64_t(-1)) != int64_t(::getppid())) return 3;
    auto spec = SpecFromJson(j);
    if (!spec.ok()) return 3;
    struct sigaction sa {};
    sa.sa_handler = OnTerminate;
    sigaction(SIGTERM, &sa, nullptr);
    if (spec->memory_limit_mib > 0) {
        rlimit limit{rlim_t(spec->memory_limit_mib) << 20, rlim_t(spec->memory_limit_mib) << 20};
        setrlimit(RLIMIT_AS, &limit);
    }
    std::optional<tbb::global_control> threads;
    if (spec->threads > 0) threads.emplace(tbb::global_control::max_allowed_parallelism, size_t(spec->threads));
    ParentPipe pipe;
    Status status;
    try {
        status = RunInChild(*spec, pipe);
    } catch (const std::bad_alloc&) {
        status = absl::ResourceExhaustedError(StrCat("out of memory: the fit needs more than the daemon's limit of ",
                                                     spec->memory_limit_mib, " MiB (--fit-memory-mib)"));
    }
    if (status.ok()) return 0;
    pipe.Send({{"error", {{"code", int(status.code())}, {"message", std::string(status.message())}}}});
    return 1;
}

}  // namespace groomlight::server
