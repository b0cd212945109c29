#include "server/job_runner.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <functional>
#include <thread>

#include "core/base/log.h"
#include "core/base/strings.h"
#include "core/capture/manifest.h"
#include "core/bundle/asset_bundle.h"
#include "core/pipeline/fit_config.h"
#include "server/fit_process.h"
#include "server/slurm_executor.h"

namespace groomlight::server {

namespace fs = std::filesystem;

namespace {

v1::JobEvent StateEvent(v1::State from, v1::State to, const std::string& reason) {
    v1::JobEvent e;
    e.mutable_state_change()->set_from(from);
    e.mutable_state_change()->set_to(to);
    e.mutable_state_change()->set_reason(reason);
    return e;
}

void SetState(v1::Job& job, v1::State to, const std::string& reason, std::vector<v1::JobEvent>& events) {
    events.push_back(StateEvent(job.state(), to, reason));
    job.set_state(to);
    if (IsTerminal(to)) job.set_end_time_unix_ms(NowUnixMs());
}

// Errors that a retry cannot fix fail the job at once.
bool Permanent(const Status& s) {
    return absl::IsInvalidArgument(s) || absl::IsFailedPrecondition(s) || absl::IsNotFound(s) || absl::IsOutOfRange(s);
}

// An attempt's log: timestamped lines, appended (kept readable after the attempt ends).
class AttemptLog {
public:
    explicit AttemptLog(fs::path path) : path_(std::move(path)) {
        std::error_code ec;
        fs::create_directories(path_.parent_path(), ec);
    }
    void Line(const std::string& text) {
        std::ofstream out(path_, std::ios::app);
        auto t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
        char stamp[32];
        std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
        out << stamp << " " << text << "\n";
    }

private:
    fs::path path_;
};

std::mutex g_job_mu;  // serialises every read-modify-write of job rows

// Read-modify-write of one job row under g_job_mu, with its events, in one transaction.
StatusOr<v1::Job> Mutate(StateStore& store, int64_t id,
                         const std::function<Status(v1::Job&, std::vector<v1::JobEvent>&)>& change) {
    std::lock_guard lock(g_job_mu);
    GROOMLIGHT_ASSIGN_OR_RETURN(v1::Job job, store.GetJob(id));
    std::vector<v1::JobEvent> events;
    GROOMLIGHT_RETURN_IF_ERROR(change(job, events));
    GROOMLIGHT_RETURN_IF_ERROR(store.UpdateJob(job, std::move(events)));
    return job;
}

}  // namespace

JobRunner::JobRunner(StateStore& store, BlobStore& blobs, CaptureLibrary& captures, RunnerOptions options)
    : store_(store), blobs_(blobs), captures_(captures), options_(std::move(options)) {}

JobRunner::~JobRunner() { Stop(); }

void JobRunner::ForgetJob(int64_t id) {
    std::error_code ec;
    fs::remove_all(options_.state_dir / "jobs" / std::to_string(id), ec);
    if (ec) GetLogger("server")->warn("jobs/{}: its folder was not removed: {}", id, ec.message());
}

fs::path JobRunner::LogPath(int64_t id, int attempt) const {
    return options_.state_dir / "jobs" / std::to_string(id) / "attempts" / std::to_string(attempt) / "log";
}

void JobRunner::Announce() {
    {
        std::lock_guard lock(mu_);
        ++event_epoch_;
    }
    event_cv_.notify_all();
}

void JobRunner::Notify() { work_cv_.notify_all(); }

std::shared_ptr<JobRunner::Running> JobRunner::RunningOf(int64_t id) {
    std::lock_guard lock(mu_);
    auto it = running_.find(id);
    return it == running_.end() ? nullptr : it->second;
}

void JobRunner::WaitForEvent(double timeout_s) {
    std::unique_lock lock(mu_);
    uint64_t epoch = event_epoch_;
    event_cv_.wait_for(lock, std::chrono::duration<double>(timeout_s),
                       [&] { return event_epoch_ != epoch || stopping_.load(); });
}

Status JobRunner::Transition(v1::Job& job, v1::State to, const std::string& reason, std::vector<v1::JobEvent> extra) {
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t id, ParseJobName(job.name(), "job"));
    const int attempt = job.attempt();
    // Only the outcome travels from the worker's copy; progress and checkpoints are in the row.
    const v1::JobError error = job.error();
    const bool has_error = job.has_error();
    const auto artifacts = job.artifacts();
    auto change = [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
        // Ownership fence: only the current attempt may move its job.
        if (j.attempt() != attempt) return absl::AbortedError("superseded attempt");
        if (has_error) *j.mutable_error() = error;
        else j.clear_error();
        *j.mutable_artifacts() = artifacts;
        SetState(j, to, reason, ev);
        for (const auto& e : extra) ev.push_back(e);
        return Status();
    };
    // A transition that cannot be stored (a full disk, an I/O error) is retried; one that still
    // fails stops the daemon, so that a restart's recovery, not a job stuck RUNNING, follows.
    auto r = Mutate(store_, id, change);
    for (int retry = 0; !r.ok() && !absl::IsAborted(r.status()) && retry < kTransitionRetries; ++retry) {
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        r = Mutate(store_, id, change);
    }
    if (!r.ok() && !absl::IsAborted(r.status())) StoreFailed(r.status());
    if (r.ok()) job = *r;
    Announce();
    return r.status();
}

void JobRunner::StoreFailed(const Status& status) {
    if (fatal_.exchange(true)) return;
    GetLogger("server.jobs")
        ->critical(
            "the job store cannot record a transition ({}); stopping so that a restart "
            "recovers every job",
            status.ToString());
    ::kill(::getpid(), SIGTERM);  // the signal thread drains and exits
}

StatusOr<int> JobRunner::Recover() {
    GROOMLIGHT_ASSIGN_OR_RETURN(auto jobs, store_.JobsInStates({v1::RUNNING, v1::PAUSING, v1::CANCELLING}));
    int requeued = 0;
    for (const v1::Job& stale : jobs) {
        GROOMLIGHT_ASSIGN_OR_RETURN(int64_t id, ParseJobName(stale.name(), "job"));
        auto r = Mutate(store_, id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
            if (j.state() == v1::CANCELLING)
                SetState(j, v1::CANCELLED, "cancelled (the server restarted while cancelling)", ev);
            else if (j.state() == v1::PAUSING)
                SetState(j, v1::PAUSED, "paused (the server restarted while pausing)", ev);
            else if (j.attempt() >= j.spec().max_attempts()) {
                j.mutable_error()->set_code(int(absl::StatusCode::kAborted));
                j.mutable_error()->set_message(
                    StrCat("interrupted ", j.attempt(), " times (max_attempts ", j.spec().max_attempts(), ")"));
                SetState(j, v1::FAILED, "crash-loop guard: attempts exhausted", ev);
            } else {
                SetState(j, v1::QUEUED, "interrupted: the server restarted; resumes from its last checkpoint", ev);
                ++requeued;
            }
            return Status();
        });
        GROOMLIGHT_RETURN_IF_ERROR(r.status());
    }
    ReconcileDependencies();
    return requeued;
}

void JobRunner::Start() {
    stopping_ = false;
    for (int i = 0; i < options_.stage1_workers; ++i) workers_.emplace_back([this] { WorkerLoop(v1::STAGE_1); });
    for (int i = 0; i < options_.stage2_workers; ++i) workers_.emplace_back([this] { WorkerLoop(v1::STAGE_2); });
}

void JobRunner::Stop() {
    {
        std::lock_guard lock(mu_);
        stopping_ = true;
        for (auto& [id, r] : running_) {
            int expected = 0;
            r->why.compare_exchange_strong(expected, int(v1::QUEUED));
            r->interrupt = true;
        }
    }
    work_cv_.notify_all();
    event_cv_.notify_all();
    for (auto& t : workers_)
        if (t.joinable()) t.join();
    workers_.clear();
}

void JobRunner::WorkerLoop(v1::Stage stage) {
    while (!stopping_) {
        v1::Job job;
        int64_t id = 0;
        if (ClaimNext(stage, job, id)) {
            RunJob(std::move(job), id);
            continue;
        }
        std::unique_lock lock(mu_);
        work_cv_.wait_for(lock, std::chrono::milliseconds(500));
    }
}

bool JobRunner::ClaimNext(v1::Stage stage, v1::Job& out, int64_t& out_id) {
    std::lock_guard claim(claim_mu_);  // one claim at a time
    if (stopping_) return false;
    auto queued = store_.JobsInStates({v1::QUEUED});
    if (!queued.ok()) return false;
    for (const v1::Job& q : *queued) {
        if (q.spec().stage() != stage) continue;
        auto id = ParseJobName(q.name(), "job");
        if (!id.ok()) continue;
        // Registered before the row says RUNNING, so that a cancel always finds it.
        auto running = std::make_shared<Running>();
        {
            std::lock_guard lock(mu_);
            running_[*id] = running;
        }
        auto r = Mutate(store_, *id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
            if (j.state() != v1::QUEUED) return absl::AbortedError("taken");
            j.set_attempt(j.attempt() + 1);
            j.set_start_time_unix_ms(NowUnixMs());
            j.set_resumed_from_iteration(j.has_latest_checkpoint() ? j.latest_checkpoint().iteration() : 0);
            SetState(j, v1::RUNNING, StrCat("attempt ", j.attempt()), ev);
            return Status();
        });
        if (!r.ok()) {
            std::lock_guard lock(mu_);
            running_.erase(*id);
            continue;
        }
        out = *r;
        out_id = *id;
        Announce();
        return true;
    }
    return false;
}

// One attempt of one job, as the adapters see it.
struct JobRunner::Attempt {
    int64_t id = 0;
    int number = 0;
    fs::path job_dir, out;  ///< the job's folder and the bundle it writes
    std::shared_ptr<Running> running;
    std::function<void(const std::string&)> log;
    std::function<void(const v1::Progress&, bool force)> progress;
};

void JobRunner::RunJob(v1::Job job, int64_t id) {
    AttemptLog alog(LogPath(id, job.attempt()));
    Attempt at;
    at.id = id;
    at.number = job.attempt();
    at.job_dir = options_.state_dir / "jobs" / std::to_string(id);
    at.out = at.job_dir / "assets";
    at.running = RunningOf(id);  // registered by ClaimNext
    at.log = [&alog](const std::string& line) { alog.Line(line); };
    at.progress = ThrottledProgress(at);
    at.log(StrCat(job.name(), " attempt ", at.number, " started (stage ", int(job.spec().stage()), ")"));
    GetLogger("server.jobs")->info("{} attempt {} started", job.name(), at.number);

    Status status = RunAttempt(job, at);
    if (status.ok()) status = PublishBundle(job, at);
    if (!status.ok()) FailOrInterrupt(job, at, status);
    {
        std::lock_guard lock(mu_);
        running_.erase(id);
    }
    ReconcileDependencies();
    Notify();
}

// Progress: throttled events, each also stored as the job's latest progress.
std::function<void(const v1::Progress&, bool)> JobRunner::ThrottledProgress(const Attempt& at) {
    auto last = std::make_shared<std::chrono::steady_clock::time_point>(std::chrono::steady_clock::now() -
                                                                        std::chrono::hours(1));
    const int64_t id = at.id;
    const int attempt = at.number;
    return [this, last, id, attempt](const v1::Progress& p, bool force) {
        auto now = std::chrono::steady_clock::now();
        if (!force && std::chrono::duration<double>(now - *last).count() < options_.progress_interval_s) return;
        *last = now;
        (void)Mutate(store_, id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
            if (j.attempt() != attempt) return absl::AbortedError("superseded attempt");
            *j.mutable_progress() = p;
            v1::JobEvent e;
            *e.mutable_progress() = p;
            ev.push_back(std::move(e));
            return Status();
        });
        Announce();
    };
}

// The job's configuration and capture, then the adapter of its kind, whose fit runs in a child
// process (fit_process.h).
Status JobRunner::RunAttempt(const v1::Job& job, Attempt& at) {
    pipeline::FitConfig config;  // checked here too, so that a bad one fails before a process starts
    if (!job.spec().config_json().empty())
        GROOMLIGHT_RETURN_IF_ERROR(pipeline::ApplyFitConfigText(job.spec().config_json(), "spec.config_json", config));
    GROOMLIGHT_ASSIGN_OR_RETURN(v1::Capture cap_row, store_.GetCapture(job.owner(), job.spec().capture()));
    ContentDigest cd{cap_row.manifest_digest().hash(), cap_row.manifest_digest().size_bytes()};
    FitAttemptSpec spec;
    GROOMLIGHT_ASSIGN_OR_RETURN(spec.capture_dir, captures_.Materialise(cap_row.manifest(), cd));
    spec.out = at.out;
    spec.config_json = job.spec().config_json();
    spec.threads = options_.threads_per_job;
    spec.memory_limit_mib = options_.fit_memory_mib;
    std::error_code ec;
    fs::remove_all(at.out, ec);
    GROOMLIGHT_RETURN_IF_ERROR(job.spec().stage() == v1::STAGE_1 ? PrepareStage1(job, at, spec)
                                                                 : PrepareStage2(job, at, spec));
    FitAttemptEvents events;
    events.progress = at.progress;
    events.log = at.log;
    events.checkpoint = [&](const fs::path& file, int iteration) {
        StoreCheckpoint(at, file, iteration);
        fs::remove(file, ec);
    };
    if (options_.executor == "slurm") return RunOnSlurm(job, at, config, spec, events);
    return RunFitAttempt(spec, events, at.running->interrupt);
}

// The same attempt as an sbatch job on the job's resources (FIT.json's "resources"); the cluster's
// own limits replace the fit-process memory limit.
Status JobRunner::RunOnSlurm(const v1::Job& job, const Attempt& at, const pipeline::FitConfig& config,
                             FitAttemptSpec spec, const FitAttemptEvents& events) {
    spec.memory_limit_mib = 0;
    SlurmAttempt sa;
    sa.job_name = StrCat("groomlight-", at.id);
    sa.resources = config.resources;
    sa.work_dir = at.job_dir;
    sa.previous_job_id = job.slurm_job_id();
    sa.submitted = [this, &at](const std::string& slurm_id) {
        (void)Mutate(store_, at.id, [&](v1::Job& j, std::vector<v1::JobEvent>&) -> Status {
            if (j.attempt() != at.number) return absl::AbortedError("superseded attempt");
            j.set_slurm_job_id(slurm_id);
            return Status();
        });
        Announce();
    };
    return RunFitAttemptOnSlurm(spec, sa, options_.slurm, events, at.running->interrupt);
}

// Stage 1: resumes from the job's latest checkpoint; each new one is stored as a blob.
Status JobRunner::PrepareStage1(const v1::Job& job, const Attempt& at, FitAttemptSpec& spec) {
    spec.stage = 1;
    spec.checkpoint = at.job_dir / "stage1.ckpt";
    spec.checkpoint_every = options_.checkpoint_every;
    std::error_code ec;
    fs::remove(spec.checkpoint, ec);
    if (job.has_latest_checkpoint()) {
        ContentDigest d{job.latest_checkpoint().digest().hash(), job.latest_checkpoint().digest().size_bytes()};
        Status copied = blobs_.CopyTo(d, spec.checkpoint);
        spec.resume = copied.ok();
        at.log(copied.ok() ? StrCat("resuming from the checkpoint of iteration ", job.latest_checkpoint().iteration())
                           : StrCat("checkpoint unusable (", copied.message(), "): starting from iteration 0"));
    }
    return Status();
}

// Stage 2: on the bundle of the stage-1 job it depends on; its checkpoint stays in the job folder.
Status JobRunner::PrepareStage2(const v1::Job& job, const Attempt& at, FitAttemptSpec& spec) {
    if (job.spec().depends_on_size() != 1)
        return absl::FailedPreconditionError("spec.depends_on: a stage-2 job needs its stage-1 job");
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t dep_id, ParseJobName(job.spec().depends_on(0), "spec.depends_on[0]"));
    GROOMLIGHT_ASSIGN_OR_RETURN(v1::Job dep, store_.GetJob(dep_id));
    if (dep.state() != v1::SUCCEEDED) return absl::FailedPreconditionError(StrCat(dep.name(), " has not succeeded"));
    for (const v1::Artifact& a : dep.artifacts())
        GROOMLIGHT_RETURN_IF_ERROR(blobs_.CopyTo({a.digest().hash(), a.digest().size_bytes()}, at.out / a.path()));
    spec.stage = 2;
    spec.checkpoint = at.job_dir / "stage2.ckpt";
    return Status();
}

void JobRunner::StoreCheckpoint(const Attempt& at, const fs::path& file, int iteration) {
    auto d = blobs_.PutFile(file);
    if (!d.ok()) {
        at.log(StrCat("checkpoint not stored: ", d.status().message()));
        return;
    }
    (void)Mutate(store_, at.id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
        if (j.attempt() != at.number) return absl::AbortedError("superseded attempt");
        GROOMLIGHT_RETURN_IF_ERROR(store_.GrantBlobs(j.owner(), {*d}));  // before the job names it
        v1::Checkpoint c;
        c.set_iteration(iteration);
        c.mutable_digest()->set_hash(d->hash);
        c.mutable_digest()->set_size_bytes(d->size);
        c.set_time_unix_ms(NowUnixMs());
        *j.mutable_latest_checkpoint() = c;
        v1::JobEvent e;
        *e.mutable_checkpoint() = c;
        ev.push_back(std::move(e));
        return Status();
    });
    Announce();
    at.log(StrCat("checkpoint at iteration ", iteration, " (blob ", d->hash.substr(0, 12), ")"));
}

// The bundle, read back whole, becomes the job's artifacts; then the job has succeeded.
Status JobRunner::PublishBundle(v1::Job& job, const Attempt& at) {
    GROOMLIGHT_RETURN_IF_ERROR(bundle::ReadBundle(at.out).status());
    std::vector<v1::Artifact> artifacts;
    for (const std::string& name : bundle::BundleFiles(at.out)) {
        GROOMLIGHT_ASSIGN_OR_RETURN(ContentDigest d, blobs_.PutFile(at.out / name));
        v1::Artifact a;
        a.set_path(name);
        a.mutable_digest()->set_hash(d.hash);
        a.mutable_digest()->set_size_bytes(d.size);
        artifacts.push_back(a);
    }
    std::sort(artifacts.begin(), artifacts.end(), [](const auto& a, const auto& b) { return a.path() < b.path(); });
    job.clear_artifacts();
    for (auto& a : artifacts) *job.add_artifacts() = a;
    GROOMLIGHT_RETURN_IF_ERROR(store_.GrantBlobs(job.owner(), JobBlobs(job)));
    job.clear_error();
    (void)Transition(job, v1::SUCCEEDED, "fit finished");
    at.log(StrCat("succeeded: ", artifacts.size(), " artifacts"));
    return Status();
}

// An attempt that stopped: interrupted (cancel, pause, shutdown), retried, or failed.
void JobRunner::FailOrInterrupt(v1::Job& job, const Attempt& at, const Status& status) {
    const int why = at.running->why.load();
    if (absl::IsCancelled(status) && why != 0) {
        v1::State to = v1::State(why);
        std::string reason = to == v1::CANCELLED ? "cancelled"
            : to == v1::PAUSED                   ? "paused at its last checkpoint"
                                                 : "server shutting down; resumes from its last checkpoint";
        (void)Transition(job, to, reason);
        at.log(reason);
        return;
    }
    // A job that lost its node (UNAVAILABLE) is not at fault: it gets more attempts, bounded so
    // that a broken cluster still ends it.
    const int allowed = job.spec().max_attempts() + (absl::IsUnavailable(status) ? kRequeuesForLostNodes : 0);
    const bool retry = !Permanent(status) && at.number < allowed;
    job.mutable_error()->set_code(int(status.code()));
    job.mutable_error()->set_message(std::string(status.message()));
    (void)Transition(job, retry ? v1::QUEUED : v1::FAILED,
                     retry ? StrCat("attempt ", at.number, " failed; retrying from the last checkpoint") : "failed");
    at.log(StrCat("failed: ", status.ToString()));
    GetLogger("server.jobs")->warn("{} attempt {} failed: {}", job.name(), at.number, status.ToString());
}

void JobRunner::ReconcileDependencies() {
    auto waiting = store_.JobsInStates({v1::WAITING_DEPENDENCY});
    if (!waiting.ok()) return;
    for (const v1::Job& w : *waiting) {
        auto id = ParseJobName(w.name(), "job");
        if (!id.ok()) continue;
        (void)Mutate(store_, *id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
            if (j.state() != v1::WAITING_DEPENDENCY) return absl::AbortedError("moved");
            bool all_done = true;
            for (const std::string& dn : j.spec().depends_on()) {
                auto did = ParseJobName(dn, "depends_on");
                auto dep = did.ok() ? store_.GetJob(*did) : StatusOr<v1::Job>(did.status());
                if (!dep.ok() || dep->state() == v1::FAILED || dep->state() == v1::CANCELLED) {
                    j.mutable_error()->set_code(int(absl::StatusCode::kFailedPrecondition));
                    j.mutable_error()->set_message(StrCat("dependency ", dn, " did not succeed"));
                    SetState(j, v1::FAILED, StrCat("dependency ", dn, " did not succeed"), ev);
                    return Status();
                }
                all_done &= dep->state() == v1::SUCCEEDED;
            }
            if (!all_done) return absl::AbortedError("still waiting");
            SetState(j, v1::QUEUED, "dependencies succeeded", ev);
            return Status();
        });
    }
    Announce();
    Notify();
}

StatusOr<v1::Job> JobRunner::Cancel(int64_t id) {
    std::shared_ptr<Running> running;
    auto r = Mutate(store_, id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
        switch (j.state()) {
            case v1::QUEUED:
            case v1::WAITING_DEPENDENCY:
            case v1::PAUSED: SetState(j, v1::CANCELLED, "cancelled", ev); return Status();
            case v1::RUNNING:
            case v1::PAUSING: {
                SetState(j, v1::CANCELLING, "cancel requested", ev);
                running = RunningOf(id);
                return Status();
            }
            case v1::CANCELLING:
            case v1::CANCELLED: return Status();  // idempotent
            default:
                return absl::FailedPreconditionError(
                    StrCat(j.name(), " is ", v1::State_Name(j.state()), "; only unfinished jobs can be cancelled"));
        }
    });
    if (running) {
        running->why = int(v1::CANCELLED);
        running->interrupt = true;
    }
    Announce();
    if (r.ok()) ReconcileDependencies();
    return r;
}

StatusOr<v1::Job> JobRunner::Pause(int64_t id) {
    std::shared_ptr<Running> running;
    auto r = Mutate(store_, id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
        switch (j.state()) {
            case v1::QUEUED:
            case v1::WAITING_DEPENDENCY: SetState(j, v1::PAUSED, "paused", ev); return Status();
            case v1::RUNNING: {
                SetState(j, v1::PAUSING, "pause requested", ev);
                running = RunningOf(id);
                return Status();
            }
            case v1::PAUSING:
            case v1::PAUSED: return Status();
            default:
                return absl::FailedPreconditionError(
                    StrCat(j.name(), " is ", v1::State_Name(j.state()), "; it cannot be paused"));
        }
    });
    if (running) {
        int expected = 0;
        running->why.compare_exchange_strong(expected, int(v1::PAUSED));
        running->interrupt = true;
    }
    Announce();
    return r;
}

StatusOr<v1::Job> JobRunner::Resume(int64_t id) {
    auto r = Mutate(store_, id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
        if (j.state() != v1::PAUSED)
            return absl::FailedPreconditionError(StrCat(j.name(), " is ", v1::State_Name(j.state()), ", not PAUSED"));
        SetState(j, j.spec().depends_on_size() > 0 ? v1::WAITING_DEPENDENCY : v1::QUEUED, "resumed", ev);
        return Status();
    });
    Announce();
    if (r.ok()) ReconcileDependencies();
    return r;
}

StatusOr<v1::Job> JobRunner::Retry(int64_t id) {
    auto r = Mutate(store_, id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
        if (j.state() != v1::FAILED && j.state() != v1::CANCELLED)
            return absl::FailedPreconditionError(
                StrCat(j.name(), " is ", v1::State_Name(j.state()), "; only FAILED or CANCELLED jobs are retried"));
        j.clear_error();
        j.mutable_spec()->set_max_attempts(j.attempt() + options_.default_max_attempts);
        SetState(j, j.spec().depends_on_size() > 0 ? v1::WAITING_DEPENDENCY : v1::QUEUED, "retry requested", ev);
        return Status();
    });
    Announce();
    if (r.ok()) ReconcileDependencies();
    return r;
}

}  // namespace groomlight::server
