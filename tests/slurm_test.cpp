// The Slurm executor end to end: a real single-node cluster (munged, slurmctld and slurmd, started
// by tests/slurm_cluster.sh in a fresh folder), the real groomlightd with --executor slurm
// submitting each attempt with sbatch, and the tiny capture fitted by srun's tasks.
#include <cstdio>
#include <cstdlib>

#define GROOMLIGHT_HARNESS_FOLDER "slurm"
#include "tests/bundle_compare.h"
#include "tests/daemon_harness.h"

namespace groomlight {
namespace {

// What a shell command printed on stdout.
std::string Shell(const std::string& command) {
    std::string out;
    FILE* pipe = popen(command.c_str(), "r");
    char buf[512];
    for (size_t n; pipe && (n = fread(buf, 1, sizeof buf, pipe)) > 0;) out.append(buf, n);
    if (pipe) pclose(pipe);
    while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
    return out;
}

// One cluster per test process (ctest runs each test in its own), stopped at exit; its
// SLURM_CONF reaches the daemons the test starts.
class SlurmCluster {
public:
    static SlurmCluster& Get() {
        static SlurmCluster cluster;
        return cluster;
    }
    ~SlurmCluster() { std::system((std::string(SLURM_CLUSTER_SCRIPT) + " stop " + dir_.string()).c_str()); }
    bool installed() const { return installed_; }
    bool up() const { return up_; }
    std::string start_log() const { return ReadText(dir_.string() + ".log"); }

private:
    SlurmCluster() : dir_(kOut / ("cluster-" + std::to_string(::getpid()))) {
        installed_ = !Shell("command -v slurmctld slurmd munged sbatch").empty();
        if (!installed_) return;
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        const std::string start =
            std::string(SLURM_CLUSTER_SCRIPT) + " start " + dir_.string() + " > " + dir_.string() + ".log 2>&1";
        up_ = std::system(start.c_str()) == 0;
        ::setenv("SLURM_CONF", (dir_ / "slurm.conf").c_str(), 1);
    }
    fs::path dir_;
    bool installed_ = false, up_ = false;
};

#define REQUIRE_CLUSTER()                                                                                   \
    do {                                                                                                    \
        if (!SlurmCluster::Get().installed())                                                               \
            GTEST_SKIP() << "Slurm is not installed (deploy/install_deps.sh installs slurm-wlm and munge)"; \
        ASSERT_TRUE(SlurmCluster::Get().up()) << SlurmCluster::Get().start_log();                           \
    } while (0)

std::string SlurmState(const std::string& slurm_id) { return Shell("squeue -h -t all -o %T -j " + slurm_id); }

std::vector<std::string> SlurmDaemonFlags() { return {"--executor", "slurm", "--slurm-poll-s", "0.2"}; }

// What a watcher saw, in order: the state changes and checkpoints, and how many progress events.
struct Seen {
    std::vector<std::string> changes;
    std::vector<int> checkpoints;
    int progress = 0;
    v1::Progress last;
};

Seen WatchToEnd(client::ServiceClient& c, const std::string& name, v1::Job& final_job) {
    Seen seen;
    auto done = c.Watch(name, [&](const v1::JobEvent& e) {
        if (e.has_state_change())
            seen.changes.push_back(v1::State_Name(e.state_change().from()) + ">" +
                                   v1::State_Name(e.state_change().to()));
        if (e.has_checkpoint()) seen.checkpoints.push_back(e.checkpoint().iteration());
        if (e.has_progress()) ++seen.progress, seen.last = e.progress();
    });
    EXPECT_TRUE(done.ok()) << done.status();
    if (done.ok()) final_job = *done;
    return seen;
}

// Stage 1 of tiny on two srun tasks (two MPI ranks) and in a local daemon: the same state changes,
// checkpoints and last progress reach the watcher, and the bundles agree to round-off.
TEST(Slurm, AJobRunsOnSrunTasksAndItsWatcherSeesWhatALocalJobShows) {
    REQUIRE_CLUSTER();
    Daemon on_slurm(FreshState("events-slurm"), SlurmDaemonFlags()), local(FreshState("events-local"));
    ASSERT_TRUE(on_slurm.Start()) << on_slurm.log();
    ASSERT_TRUE(local.Start()) << local.log();
    const std::string config =
        R"({"iterations": 40, "cache_spp": 4, "refresh_every": 50, "stage2": {"select": false},
            "resources": {"nodes": 1, "tasks": 2}})";
    v1::Job jobs[2];
    Seen seen[2];
    fs::path assets[2] = {kOut / "events-slurm-assets", kOut / "events-local-assets"};
    Daemon* daemons[2] = {&on_slurm, &local};
    for (int i = 0; i < 2; ++i) {
        auto c = daemons[i]->Client();
        auto cap = c.UploadCapture(TinyCapture());
        ASSERT_TRUE(cap.ok()) << cap.status();
        auto job = c.CreateJob(Spec(cap->name(), v1::STAGE_1, config), "events");
        ASSERT_TRUE(job.ok()) << job.status();
        seen[i] = WatchToEnd(c, job->name(), jobs[i]);
        ASSERT_EQ(jobs[i].state(), v1::SUCCEEDED) << jobs[i].DebugString() << daemons[i]->log();
        DownloadTo(c, jobs[i], assets[i]);
    }
    EXPECT_EQ(seen[0].changes, seen[1].changes);
    EXPECT_EQ(seen[0].checkpoints, seen[1].checkpoints);
    EXPECT_FALSE(seen[0].checkpoints.empty());
    EXPECT_GT(seen[0].progress, 0);
    EXPECT_EQ(seen[0].last.stage(), seen[1].last.stage());
    EXPECT_EQ(seen[0].last.iteration(), seen[1].last.iteration());
    EXPECT_EQ(seen[0].last.total_iterations(), seen[1].last.total_iterations());
    EXPECT_NEAR(seen[0].last.loss(), seen[1].last.loss(), 1e-9 * seen[1].last.loss());
    // It did run in Slurm, as one job of two tasks, and the local daemon did not.
    const std::string id = jobs[0].slurm_job_id();
    ASSERT_FALSE(id.empty());
    EXPECT_TRUE(jobs[1].slurm_job_id().empty());
    EXPECT_EQ(SlurmState(id), "COMPLETED");
    EXPECT_NE(Shell("scontrol show job -o " + id).find("NumTasks=2"), std::string::npos);
    ExpectBundlesWithin(assets[0], assets[1], 1e-9);
}

// Cancel while the fit runs: the daemon scancels the Slurm job, which Slurm records as cancelled.
TEST(Slurm, CancelReachesScancel) {
    REQUIRE_CLUSTER();
    Daemon d(FreshState("cancel"), SlurmDaemonFlags());
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto job = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "cancel");
    ASSERT_TRUE(job.ok()) << job.status();
    auto running = WaitFor(c, job->name(),
                           [](const v1::Job& j) { return !j.slurm_job_id().empty() && j.progress().iteration() > 0; });
    ASSERT_TRUE(running.ok()) << running.status() << d.log();
    EXPECT_EQ(SlurmState(running->slurm_job_id()), "RUNNING");
    ASSERT_TRUE(c.Control("cancel", job->name()).ok());
    auto done = WaitFor(c, job->name(), [](const v1::Job& j) { return IsTerminalState(j.state()); });
    ASSERT_TRUE(done.ok()) << done.status();
    EXPECT_EQ(done->state(), v1::CANCELLED) << done->DebugString();
    EXPECT_EQ(SlurmState(running->slurm_job_id()), "CANCELLED");
}

// The node under a running job goes down (Slurm kills the job: NODE_FAIL). The daemon submits
// the job again, the new Slurm job resumes from the stored checkpoint, and the bundle is the one
// an uninterrupted fit writes. (A drained node would let the job finish: Slurm only stops giving
// it new work.)
TEST(Slurm, AJobWhoseNodeFailsIsSubmittedAgainAndResumesFromItsCheckpoint) {
    REQUIRE_CLUSTER();
    const char* config =
        R"({"iterations": 200, "validate_every": 0, "patience": 0, "cache_spp": 4, "refresh_every": 50})";
    Daemon d(FreshState("node-fail"), SlurmDaemonFlags());
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto job = c.CreateJob(Spec(cap->name(), v1::STAGE_1, config), "node-fail");
    ASSERT_TRUE(job.ok()) << job.status();
    auto mid = WaitFor(c, job->name(), [](const v1::Job& j) {
        return !j.slurm_job_id().empty() && j.latest_checkpoint().iteration() >= 10;
    });
    ASSERT_TRUE(mid.ok()) << mid.status() << d.log();
    Shell("scontrol update NodeName=localhost State=DOWN Reason=groomlight-test 2>&1");
    auto again =
        WaitFor(c, job->name(), [&](const v1::Job& j) { return j.attempt() >= 2 || IsTerminalState(j.state()); });
    ASSERT_TRUE(again.ok()) << again.status();
    Shell("scontrol update NodeName=localhost State=RESUME 2>&1");  // unless it has registered again already
    auto done = WaitFor(
        c, job->name(), [](const v1::Job& j) { return IsTerminalState(j.state()); }, 180);
    ASSERT_TRUE(done.ok()) << done.status();
    ASSERT_EQ(done->state(), v1::SUCCEEDED) << done->DebugString() << d.log();
    EXPECT_EQ(SlurmState(mid->slurm_job_id()), "NODE_FAIL");
    EXPECT_NE(done->slurm_job_id(), mid->slurm_job_id());
    EXPECT_EQ(done->attempt(), 2);
    EXPECT_GE(done->resumed_from_iteration(), mid->latest_checkpoint().iteration());
    std::cerr << "node down after checkpoint " << mid->latest_checkpoint().iteration() << " (Slurm job "
              << mid->slurm_job_id() << "); Slurm job " << done->slurm_job_id() << " resumed from iteration "
              << done->resumed_from_iteration() << "\n";
    ExpectTheBundleOfAnUninterruptedFit(c, *done, config, "node-fail");
}

}  // namespace
}  // namespace groomlight
