// The real groomlightd as end-to-end tests drive it: a daemon process on a fresh state folder,
// the tiny capture, job specs and waits, and bundle comparisons. Shared by the service and the
// Slurm suites (each includes it once, in its own test binary).
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/service/service_client.h"
#include "core/base/strings.h"
#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/pipeline/fit_job.h"
#include "core/synth/synthesize.h"

extern char** environ;

namespace groomlight {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

#ifndef GROOMLIGHT_HARNESS_FOLDER
#define GROOMLIGHT_HARNESS_FOLDER "service"
#endif
const fs::path kOut = fs::path(GROOMLIGHT_TEST_OUTPUT) / GROOMLIGHT_HARNESS_FOLDER;

bool IsTerminalState(v1::State s) { return s == v1::SUCCEEDED || s == v1::FAILED || s == v1::CANCELLED; }

// The tiny capture, made once for the whole suite.
const fs::path& TinyCapture() {
    static fs::path dir = [] {
        // Per process: ctest runs each TEST in its own process, two at a time.
        fs::path d = kOut / ("tiny-" + std::to_string(::getpid()));
        auto config = synth::Preset("tiny");
        synth::SynthControl c;
        c.overwrite = true;
        auto r = synth::Synthesize(*config, d, GROOMLIGHT_SHARED_DATA, c);
        EXPECT_TRUE(r.ok()) << r.status();
        return d;
    }();
    return dir;
}

std::string ReadText(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// One groomlightd process on a state directory.
class Daemon {
public:
    explicit Daemon(fs::path state, std::vector<std::string> extra = {}, std::string listen = "127.0.0.1:0")
        : state_(std::move(state)), extra_(std::move(extra)), listen_(std::move(listen)) {}
    ~Daemon() { Kill(SIGKILL); }

    // Starts and waits for the port file; false if the process exits first.
    bool Start() {
        fs::path port_file = state_.string() + ".port";
        fs::remove(port_file);
        std::vector<std::string> args = {
            GROOMLIGHTD,        "--state-dir", state_.string(), "--listen",           listen_, "--port-file",
            port_file.string(), "--log-level", "warn",          "--checkpoint-every", "10"};
        for (auto& e : extra_) args.push_back(e);
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        posix_spawn_file_actions_t fa;
        posix_spawn_file_actions_init(&fa);
        log_ = state_.string() + ".log";
        posix_spawn_file_actions_addopen(&fa, 2, log_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
        int rc = posix_spawn(&pid_, args[0].c_str(), &fa, nullptr, argv.data(), environ);
        posix_spawn_file_actions_destroy(&fa);
        if (rc != 0) return false;
        for (int i = 0; i < 300; ++i) {
            if (fs::exists(port_file)) {
                port_ = std::stoi(ReadText(port_file));
                return true;
            }
            int status = 0;
            if (waitpid(pid_, &status, WNOHANG) == pid_) {
                exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128;
                pid_ = 0;
                return false;
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        return false;
    }
    void Kill(int sig) {
        if (pid_ <= 0) return;
        ::kill(pid_, sig);
        int status = 0;
        waitpid(pid_, &status, 0);
        exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        pid_ = 0;
    }
    // SIGTERM; returns the seconds to exit (or -1 past `bound_s`, then kills).
    double Terminate(double bound_s) {
        ::kill(pid_, SIGTERM);
        const double seconds = WaitForExit(bound_s);
        if (seconds < 0) Kill(SIGKILL);
        return seconds;
    }
    // Waits for the process to exit by itself; the seconds it took, or -1 past `bound_s`.
    double WaitForExit(double bound_s) {
        auto t0 = Clock::now();
        while (std::chrono::duration<double>(Clock::now() - t0).count() < bound_s) {
            int status = 0;
            if (waitpid(pid_, &status, WNOHANG) == pid_) {
                exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
                pid_ = 0;
                return std::chrono::duration<double>(Clock::now() - t0).count();
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
        }
        return -1;
    }
    std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
    pid_t pid() const { return pid_; }
    int exit_code() const { return exit_code_; }
    std::string log() const { return ReadText(log_); }
    client::ServiceClient Client(const std::string& token = "") const {
        client::ConnectOptions o;
        o.server = address();
        o.token = token;
        return client::ServiceClient(o);
    }

private:
    fs::path state_;
    std::vector<std::string> extra_;
    std::string listen_;
    std::string log_;
    pid_t pid_ = 0;
    int port_ = 0, exit_code_ = -1;
};

fs::path FreshState(const std::string& name) {
    fs::path p = kOut / name;
    fs::remove_all(p);
    fs::create_directories(p.parent_path());
    return p;
}

v1::JobSpec Spec(const std::string& capture, v1::Stage stage, const std::string& config,
                 const std::string& depends = "") {
    v1::JobSpec s;
    s.set_capture(capture);
    s.set_stage(stage);
    s.set_config_json(config);
    if (!depends.empty()) s.add_depends_on(depends);
    return s;
}

constexpr const char* kQuickConfig =
    R"({"iterations": 40, "cache_spp": 4, "refresh_every": 50,
        "stage2": {"select": false, "view_degree": 1, "light_degree": 0, "anchors": 2, "strand_fraction": 0.5}})";
constexpr const char* kLongConfig =
    R"({"iterations": 400, "validate_every": 0, "patience": 0, "cache_spp": 4, "refresh_every": 50})";

// Waits until `pred(job)` or the timeout.
StatusOr<v1::Job> WaitFor(client::ServiceClient& c, const std::string& name,
                          const std::function<bool(const v1::Job&)>& pred, double timeout_s = 60) {
    auto t0 = Clock::now();
    while (true) {
        auto j = c.GetJob(name);
        if (!j.ok() || pred(*j)) return j;
        if (std::chrono::duration<double>(Clock::now() - t0).count() > timeout_s)
            return absl::DeadlineExceededError("timed out: " + j->DebugString());
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
}

// appearance.json without the fields that time a run.
nlohmann::json WithoutTimings(nlohmann::json j) {
    if (j.is_object()) {
        nlohmann::json out = nlohmann::json::object();
        for (auto it = j.begin(); it != j.end(); ++it)
            if (it.key().find("seconds") == std::string::npos && it.key().find("peak_rss") == std::string::npos &&
                it.key() != "stage1_cache_refreshes" && it.key() != "stage1_resumed_from")
                out[it.key()] = WithoutTimings(it.value());
        return out;
    }
    if (j.is_array()) {
        nlohmann::json out = nlohmann::json::array();
        for (auto& e : j) out.push_back(WithoutTimings(e));
        return out;
    }
    return j;
}

// Same fitted content: the volumes' pixels bit for bit (the EXR headers carry a write time),
// residual.bin byte for byte, appearance.json (the curves included) up to timings, peak memory,
// the iteration a run resumed from and the cache-refresh count (a resumed run rebuilds its cache once more, from the same
// sampling parameters).
// A stage-1 fit of tiny here, as the daemon runs it (same configuration, checkpoints every 10).
void LocalStage1(const char* config_json, const fs::path& out, pipeline::FitConfig& config) {
    ASSERT_TRUE(pipeline::ApplyFitConfigText(config_json, "test", config).ok());
    config.stage1.checkpoint_every = 10;
    config.stage1.checkpoint = out.string() + ".ckpt";
    auto cap = capture::LoadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok());
    fs::remove_all(out);
    ASSERT_TRUE(pipeline::RunStage1Job(*cap, config, out, "groomlightd", {}).ok());
}

// The artifacts of a finished job, downloaded (and digest-checked) into a fresh folder.
void DownloadTo(client::ServiceClient& c, const v1::Job& job, const fs::path& dir) {
    fs::remove_all(dir);
    ASSERT_TRUE(c.Download(job, dir).ok());
}

void ExpectSameBundle(const fs::path& a, const fs::path& b);

// A job that was interrupted and resumed, downloaded as `name`-assets, against a stage-1 fit of
// tiny here with the same configuration that nothing interrupted (`name`-local).
void ExpectTheBundleOfAnUninterruptedFit(client::ServiceClient& c, const v1::Job& job, const char* config_json,
                                         const std::string& name) {
    const fs::path served = kOut / (name + "-assets"), local = kOut / (name + "-local");
    DownloadTo(c, job, served);
    pipeline::FitConfig config;
    LocalStage1(config_json, local, config);
    ExpectSameBundle(served, local);
}

void ExpectSameBundle(const fs::path& a, const fs::path& b) {
    for (const char* f : {"sigma_a.exr", "rotation.exr"}) {
        auto ia = capture::ReadImage(a / f), ib = capture::ReadImage(b / f);
        ASSERT_TRUE(ia.ok() && ib.ok()) << f;
        EXPECT_EQ(ia->pixels, ib->pixels) << f << " differs";
    }
    if (fs::exists(a / "residual.bin") || fs::exists(b / "residual.bin")) {
        EXPECT_EQ(ReadText(a / "residual.bin"), ReadText(b / "residual.bin"));
    }
    EXPECT_EQ(WithoutTimings(nlohmann::json::parse(ReadText(a / "appearance.json"))),
              WithoutTimings(nlohmann::json::parse(ReadText(b / "appearance.json"))));
}

}  // namespace
}  // namespace groomlight
