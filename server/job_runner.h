// The job queues: one queue per stage, each served by its own worker threads, each attempt's fit
// (pipeline::RunStage1Job / RunStage2Job) in a child process (fit_process.h) with progress,
// cancellation, pause and checkpoints stored as blobs. Every transition goes through the state store first, so a crash
// at any point leaves a state that Recover() turns back into queued work.
#pragma once

#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/base/status.h"
#include "groomlight/v1/jobs.pb.h"
#include "server/blob_store.h"
#include "server/capture_library.h"
#include "server/daemon_options.h"
#include "server/fit_process.h"
#include "server/state_store.h"

namespace groomlight::capture {
struct Capture;
}
namespace groomlight::pipeline {
struct FitConfig;
}

namespace groomlight::server {

class JobRunner {
public:
    JobRunner(StateStore& store, BlobStore& blobs, CaptureLibrary& captures, RunnerOptions options);
    ~JobRunner();

    /// Before serving: RUNNING/PAUSING -> QUEUED (attempt counted; past max_attempts -> FAILED,
    /// the crash-loop guard), CANCELLING -> CANCELLED. Returns the jobs re-queued.
    /// True once a job transition could not be stored: the daemon stops and exits non-zero.
    bool fatal() const { return fatal_; }
    StatusOr<int> Recover();
    void Start();
    /// Stops the workers: running fits are interrupted and go back to QUEUED (they resume from
    /// their checkpoint on the next start). Returns within about a fit iteration.
    void Stop();

    /// New work or a dependency change: wake the workers.
    void Notify();
    StatusOr<v1::Job> Cancel(int64_t id);
    StatusOr<v1::Job> Pause(int64_t id);
    StatusOr<v1::Job> Resume(int64_t id);
    StatusOr<v1::Job> Retry(int64_t id);
    /// Removes a deleted (finished) job's folder: its attempts' logs and working copies.
    void ForgetJob(int64_t id);

    /// Blocks until any job gets an event, or the timeout, or Stop (callers re-read the store).
    void WaitForEvent(double timeout_s);
    bool stopping() const { return stopping_.load(); }
    std::filesystem::path LogPath(int64_t id, int attempt) const;

private:
    struct Running {
        std::atomic<bool> interrupt{false};
        std::atomic<int> why{0};  // v1::State the interruption leads to (CANCELLED, PAUSED, QUEUED)
    };
    std::shared_ptr<Running> RunningOf(int64_t id);  ///< null when the job is not on a worker
    void WorkerLoop(v1::Stage stage);
    bool ClaimNext(v1::Stage stage, v1::Job& job, int64_t& id);
    struct Attempt;
    void RunJob(v1::Job job, int64_t id);
    std::function<void(const v1::Progress&, bool)> ThrottledProgress(const Attempt& attempt);
    Status RunAttempt(const v1::Job& job, Attempt& attempt);
    Status RunOnSlurm(const v1::Job& job, const Attempt& attempt, const pipeline::FitConfig& config,
                      FitAttemptSpec spec, const FitAttemptEvents& events);
    // One adapter per job kind: what its fit process needs.
    Status PrepareStage1(const v1::Job& job, const Attempt& attempt, FitAttemptSpec& spec);
    Status PrepareStage2(const v1::Job& job, const Attempt& attempt, FitAttemptSpec& spec);
    void StoreCheckpoint(const Attempt& attempt, const std::filesystem::path& file, int iteration);
    Status PublishBundle(v1::Job& job, const Attempt& attempt);
    void FailOrInterrupt(v1::Job& job, const Attempt& attempt, const Status& status);
    /// Moves WAITING_DEPENDENCY jobs whose dependency finished to QUEUED, or FAILED.
    void ReconcileDependencies();
    Status Transition(v1::Job& job, v1::State to, const std::string& reason, std::vector<v1::JobEvent> extra = {});
    void Announce();
    /// A transition could not be stored even after retries: stop the daemon (SIGTERM to itself).
    void StoreFailed(const Status& status);
    static constexpr int kTransitionRetries = 6;
    static constexpr int kRequeuesForLostNodes = 5;

    StateStore& store_;
    BlobStore& blobs_;
    CaptureLibrary& captures_;
    RunnerOptions options_;
    std::vector<std::thread> workers_;
    std::atomic<bool> stopping_{false};
    std::atomic<bool> fatal_{false};
    std::mutex claim_mu_;  // one claim at a time
    std::mutex mu_;  // the running map and the condition variables (never held while taking a job row)
    std::condition_variable work_cv_, event_cv_;
    uint64_t event_epoch_ = 0;
    std::map<int64_t, std::shared_ptr<Running>> running_;
};

}  // namespace groomlight::server
