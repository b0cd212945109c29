#include "server/job_runner.h"

#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <functional>

#include "core/base/log.h"
#include "core/base/strings.h"
#include "core/capture/manifest.h"
#include "core/pipeline/fit_job.h"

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

v1::Progress MakeProgress(const std::string& stage, int step, int total, double loss, double psnr, double elapsed, double eta) {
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
StatusOr<v1::Job> Mutate(StateStore& store, int64_t id, const std::function<Status(v1::Job&, std::vector<v1::JobEvent>&)>& change) {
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
    event_cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return event_epoch_ != epoch || stopping_.load(); });
}

Status JobRunner::Transition(v1::Job& job, v1::State to, const std::string& reason, std::vector<v1::JobEvent> extra) {
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t id, ParseJobName(job.name(), "job"));
    const int attempt = job.attempt();
    // Only the outcome travels from the worker's copy; progress and checkpoints are in the row.
    const v1::JobError error = job.error();
    const bool has_error = job.has_error();
    const auto artifacts = job.artifacts();
    auto r = Mutate(store_, id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
        // Ownership fence: only the current attempt may move its job.
        if (j.attempt() != attempt) return absl::AbortedError("superseded attempt");
        if (has_error) *j.mutable_error() = error;
        else j.clear_error();
        *j.mutable_artifacts() = artifacts;
        SetState(j, to, reason, ev);
        for (auto& e : extra) ev.push_back(std::move(e));
        return Status();
    });
    if (r.ok()) job = *r;
    Announce();
    return r.status();
}

StatusOr<int> JobRunner::Recover() {
    GROOMLIGHT_ASSIGN_OR_RETURN(auto jobs, store_.JobsInStates({v1::RUNNING, v1::PAUSING, v1::CANCELLING}));
    int requeued = 0;
    for (const v1::Job& stale : jobs) {
        GROOMLIGHT_ASSIGN_OR_RETURN(int64_t id, ParseJobName(stale.name(), "job"));
        auto r = Mutate(store_, id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
            if (j.state() == v1::CANCELLING) SetState(j, v1::CANCELLED, "cancelled (the server restarted while cancelling)", ev);
            else if (j.state() == v1::PAUSING) SetState(j, v1::PAUSED, "paused (the server restarted while pausing)", ev);
            else if (j.attempt() >= j.spec().max_attempts()) {
                j.mutable_error()->set_code(int(absl::StatusCode::kAborted));
                j.mutable_error()->set_message(StrCat("interrupted ", j.attempt(), " times (max_attempts ", j.spec().max_attempts(), ")"));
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
        if (ClaimNext(stage, job)) {
            RunJob(std::move(job));
            continue;
        }
        std::unique_lock lock(mu_);
        work_cv_.wait_for(lock, std::chrono::milliseconds(500));
    }
}

bool JobRunner::ClaimNext(v1::Stage stage, v1::Job& out) {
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
        Announce();
        return true;
    }
    return false;
}

void JobRunner::RunJob(v1::Job job) {
    const int64_t id = *ParseJobName(job.name(), "job");
    const int attempt = job.attempt();
    std::shared_ptr<Running> running = RunningOf(id);  // registered by ClaimNext
    auto log = GetLogger("server.jobs");
    AttemptLog alog(LogPath(id, attempt));
    const fs::path job_dir = options_.state_dir / "jobs" / std::to_string(id);
    const fs::path out = job_dir / "assets";
    alog.Line(StrCat(job.name(), " attempt ", attempt, " started (stage ", int(job.spec().stage()), ")"));
    log->info("{} attempt {} started", job.name(), attempt);

    // Progress: throttled events, each also stored as the job's latest progress.
    auto last_progress = std::chrono::steady_clock::now() - std::chrono::hours(1);
    auto publish_progress = [&](const v1::Progress& p, bool force) {
        auto now = std::chrono::steady_clock::now();
        if (!force && std::chrono::duration<double>(now - last_progress).count() < options_.progress_interval_s) return;
        last_progress = now;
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

    auto run = [&]() -> Status {
        pipeline::FitConfig config;
        if (!job.spec().config_json().empty())
            GROOMLIGHT_RETURN_IF_ERROR(pipeline::ApplyFitConfigText(job.spec().config_json(), "spec.config_json", config));
        GROOMLIGHT_ASSIGN_OR_RETURN(v1::Capture cap_row, store_.GetCapture(job.owner(), job.spec().capture()));
        ContentDigest cd{cap_row.manifest_digest().hash(), cap_row.manifest_digest().size_bytes()};
        GROOMLIGHT_ASSIGN_OR_RETURN(fs::path cap_dir, captures_.Materialise(cap_row.manifest(), cd));
        GROOMLIGHT_ASSIGN_OR_RETURN(capture::Capture cap, capture::LoadCapture(cap_dir));
        std::error_code ec;
        if (job.spec().stage() == v1::STAGE_1) {
            stage1::Stage1Options& o = config.stage1;
            o.checkpoint = job_dir / "stage1.ckpt";
            if (o.checkpoint_every == 0) o.checkpoint_every = options_.checkpoint_every;
            stage1::Stage1Control control;
            control.cancel = &running->interrupt;
            fs::remove(o.checkpoint, ec);
            if (job.has_latest_checkpoint()) {
                ContentDigest d{job.latest_checkpoint().digest().hash(), job.latest_checkpoint().digest().size_bytes()};
                Status copied = blobs_.CopyTo(d, o.checkpoint);
                if (copied.ok()) {
                    control.resume = true;
                    alog.Line(StrCat("resuming from the checkpoint of iteration ", job.latest_checkpoint().iteration()));
                } else {
                    alog.Line(StrCat("checkpoint unusable (", copied.message(), "): starting from iteration 0"));
                }
            }
            control.progress = [&](const stage1::Stage1Progress& p) {
                publish_progress(MakeProgress("stage 1", p.iteration, p.total, p.loss, p.heldout_psnr_db, p.elapsed_s, p.eta_s),
                                 p.iteration == p.total || p.heldout_psnr_db != 0);
            };
            control.checkpointed = [&](int iteration) {
                auto d = blobs_.PutFile(o.checkpoint);
                if (!d.ok()) { alog.Line(StrCat("checkpoint not stored: ", d.status().message())); return; }
                (void)Mutate(store_, id, [&](v1::Job& j, std::vector<v1::JobEvent>& ev) -> Status {
                    if (j.attempt() != attempt) return absl::AbortedError("superseded attempt");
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
                alog.Line(StrCat("checkpoint at iteration ", iteration, " (blob ", d->hash.substr(0, 12), ")"));
            };
            fs::remove_all(out, ec);
            GROOMLIGHT_ASSIGN_OR_RETURN(stage1::Stage1Result r, pipeline::RunStage1Job(cap, config, out, "groomlightd", control));
            alog.Line(StrCat("stage 1 done: ", r.iterations_run, " iterations (resumed from ", r.resumed_from, "), held-out ",
                             r.heldout_psnr_db, " dB, ", r.seconds, " s"));
        } else {
            if (job.spec().depends_on_size() != 1) return absl::FailedPreconditionError("spec.depends_on: a stage-2 job needs its stage-1 job");
            GROOMLIGHT_ASSIGN_OR_RETURN(int64_t dep_id, ParseJobName(job.spec().depends_on(0), "spec.depends_on[0]"));
            GROOMLIGHT_ASSIGN_OR_RETURN(v1::Job dep, store_.GetJob(dep_id));
            if (dep.state() != v1::SUCCEEDED) return absl::FailedPreconditionError(StrCat(dep.name(), " has not succeeded"));
            fs::remove_all(out, ec);
            for (const v1::Artifact& a : dep.artifacts())
                GROOMLIGHT_RETURN_IF_ERROR(blobs_.CopyTo({a.digest().hash(), a.digest().size_bytes()}, out / a.path()));
            config.stage2.checkpoint = job_dir / "stage2.ckpt";
            stage2::Stage2Control control;
            control.cancel = &running->interrupt;
            control.resume = true;  // the candidates of an interrupted attempt are not solved again
            control.progress = [&](const stage2::Stage2Progress& p) {
                publish_progress(MakeProgress("stage 2: " + p.phase, p.step, p.total, p.loss, p.heldout_psnr_db, p.elapsed_s, p.eta_s),
                                 p.step == p.total);
            };
            GROOMLIGHT_ASSIGN_OR_RETURN(stage2::Stage2Result r, pipeline::RunStage2Job(cap, config, out, control));
            alog.Line(StrCat("stage 2 done: ", r.model.config().ToString(), ", held-out ", r.heldout_psnr_stage1_db, " -> ",
                             r.heldout_psnr_db, " dB, ", r.seconds, " s"));
        }
        return Status();
    };

    Status status;
    if (options_.threads_per_job > 0) {
        tbb::task_arena arena(options_.threads_per_job);
        arena.execute([&] { status = run(); });
    } else {
        status = run();
    }

    if (status.ok()) {
        // The bundle becomes the job's artifacts (checkpoints excluded).
        std::vector<v1::Artifact> artifacts;
        std::error_code ec;
        for (const auto& e : fs::recursive_directory_iterator(out, ec)) {
            if (!e.is_regular_file() || e.path().extension() == ".ckpt") continue;
            auto d = blobs_.PutFile(e.path());
            if (!d.ok()) { status = d.status(); break; }
            v1::Artifact a;
            a.set_path(fs::relative(e.path(), out).generic_string());
            a.mutable_digest()->set_hash(d->hash);
            a.mutable_digest()->set_size_bytes(d->size);
            artifacts.push_back(a);
        }
        std::sort(artifacts.begin(), artifacts.end(), [](const auto& a, const auto& b) { return a.path() < b.path(); });
        if (status.ok()) {
            job.clear_artifacts();
            for (auto& a : artifacts) *job.add_artifacts() = a;
            job.clear_error();
            (void)Transition(job, v1::SUCCEEDED, "fit finished");
            alog.Line(StrCat("succeeded: ", artifacts.size(), " artifacts"));
        }
    }
    if (!status.ok()) {
        int why = running->why.load();
        if (absl::IsCancelled(status) && why != 0) {
            v1::State to = v1::State(why);
            std::string reason = to == v1::CANCELLED ? "cancelled" : to == v1::PAUSED ? "paused at its last checkpoint"
                                                                                     : "server shutting down; resumes from its last checkpoint";
            (void)Transition(job, to, reason);
            alog.Line(reason);
        } else {
            bool retry = !Permanent(status) && attempt < job.spec().max_attempts();
            job.mutable_error()->set_code(int(status.code()));
            job.mutable_error()->set_message(std::string(status.message()));
            (void)Transition(job, retry ? v1::QUEUED : v1::FAILED,
                             retry ? StrCat("attempt ", attempt, " failed; retrying from the last checkpoint") : "failed");
            alog.Line(StrCat("failed: ", status.ToString()));
            log->warn("{} attempt {} failed: {}", job.name(), attempt, status.ToString());
        }
    }
    {
        std::lock_guard lock(mu_);
        running_.erase(id);
    }
    ReconcileDependencies();
    Notify();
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
            case v1::QUEUED: case v1::WAITING_DEPENDENCY: case v1::PAUSED:
                SetState(j, v1::CANCELLED, "cancelled", ev);
                return Status();
            case v1::RUNNING: case v1::PAUSING: {
                SetState(j, v1::CANCELLING, "cancel requested", ev);
                running = RunningOf(id);
                return Status();
            }
            case v1::CANCELLING: case v1::CANCELLED:
                return Status();  // idempotent
            default:
                return absl::FailedPreconditionError(StrCat(j.name(), " is ", v1::State_Name(j.state()), "; only unfinished jobs can be cancelled"));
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
            case v1::QUEUED: case v1::WAITING_DEPENDENCY:
                SetState(j, v1::PAUSED, "paused", ev);
                return Status();
            case v1::RUNNING: {
                SetState(j, v1::PAUSING, "pause requested", ev);
                running = RunningOf(id);
                return Status();
            }
            case v1::PAUSING: case v1::PAUSED:
                return Status();
            default:
                return absl::FailedPreconditionError(StrCat(j.name(), " is ", v1::State_Name(j.state()), "; it cannot be paused"));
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
            return absl::FailedPreconditionError(StrCat(j.name(), " is ", v1::State_Name(j.state()), "; only FAILED or CANCELLED jobs are retried"));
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
