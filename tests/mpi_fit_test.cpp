// Data-parallel fits with the real binary under a real mpirun on this machine: N ranks fit what
// one fits (to round-off, stated below), a checkpoint of two ranks resumes on one, and a rank
// killed mid-fit ends the job instead of leaving the other waiting.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/bundle_compare.h"
#include "tests/cheap_fit.h"

namespace {

namespace fs = std::filesystem;
using groomlight::ExpectBundlesWithin;
const std::string kBin = std::string(GROOMLIGHT_BIN_DIR) + "/groomlight";
// Root may run mpirun only when it says so; --oversubscribe lets 2 ranks share fewer cores.
const std::string kMpirun = "mpirun --allow-run-as-root --oversubscribe --bind-to none";

// What N ranks may differ from one by: the gradient's sums are added in another order (each rank
// sums its rows, the root adds the ranks), about 1e-16 relative per step. Measured on `tiny`
// over 200 iterations and both stages: under 1e-12 relative in every fitted number.
constexpr double kRoundOff = 1e-9;

int RunShell(const std::string& cmd) {
    int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

fs::path TestDir(const std::string& name) {
    fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "mpi" / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

// The tiny capture, made once for the suite.
const fs::path& Tiny() {
    static const fs::path tiny = [] {
        fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "mpi" / "tiny";
        EXPECT_EQ(RunShell(kBin + " synth --preset tiny --overwrite --quiet --out " + dir.string() + " > /dev/null"),
                  0);
        return dir;
    }();
    return tiny;
}

// FIT.json of these fits: the plumbing tests' cheap cache (tests/cheap_fit.h).
const fs::path& CheapConfig() {
    static const fs::path path = [] {
        fs::path p = fs::path(GROOMLIGHT_TEST_OUTPUT) / "mpi" / "cheap_fit.json";
        fs::create_directories(p.parent_path());
        std::ofstream(p) << "{" << groomlight::kCheapCacheKeys << "}\n";
        return p;
    }();
    return path;
}

std::string Fit(int ranks, const fs::path& out, const std::string& extra = "") {
    return kMpirun + " -np " + std::to_string(ranks) + " " + kBin + " fit --local " + Tiny().string() + " -o " +
        out.string() + " --quiet --threads 1 --config " + CheapConfig().string() + " " + extra;
}

nlohmann::json ReadJson(const fs::path& path) {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
}

TEST(MpiFit, TwoRanksFitTheBundleOneRankFits) {
    const fs::path dir = TestDir("same");
    // Both stages with every selection on, at half the default iterations (CI's time).
    ASSERT_EQ(RunShell(Fit(1, dir / "one", "--iterations 100") + " > /dev/null"), 0);
    ASSERT_EQ(RunShell(Fit(2, dir / "two", "--iterations 100") + " > /dev/null"), 0);
    ExpectBundlesWithin(dir / "one", dir / "two", kRoundOff);
    // Not vacuous: the fit moved away from its start and the two bundles were written apart.
    const nlohmann::json two = ReadJson(dir / "two" / "appearance.json");
    EXPECT_GT(std::abs(two["stage1"]["beta_m"].get<double>() - 0.25), 0.01) << two["stage1"].dump();
    EXPECT_TRUE(two.contains("residual"));
}

// The pids of the ranks of the fit that writes into `out`.
std::vector<pid_t> RankPids(const fs::path& out) {
    std::vector<pid_t> pids;
    FILE* pipe = popen(("pgrep -f -- '^" + kBin + " fit --local .* -o " + out.string() + " '").c_str(), "r");
    for (int pid = 0; pipe && fscanf(pipe, "%d", &pid) == 1;) pids.push_back(pid_t(pid));
    if (pipe) pclose(pipe);
    return pids;
}

// A rank killed with SIGKILL after the first checkpoint: mpirun ends the other rank and exits
// non-zero within seconds, the checkpoint stays whole, and one rank resumes it to the end of an
// uninterrupted run.
TEST(MpiFit, AKilledRankEndsTheJobAndOneRankResumesItsCheckpoint) {
    const fs::path dir = TestDir("resume");
    const std::string stage1 = "--stage 1 --iterations 80";
    ASSERT_EQ(RunShell(Fit(1, dir / "whole", stage1) + " > /dev/null"), 0);
    const fs::path out = dir / "killed";
    pid_t launcher = fork();
    ASSERT_GE(launcher, 0);
    if (launcher == 0) {
        execl("/bin/sh", "sh", "-c", (Fit(2, out, stage1) + " > /dev/null 2>&1").c_str(), (char*)nullptr);
        _exit(127);
    }
    const auto start = std::chrono::steady_clock::now();
    auto waited = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
    while (!fs::exists(out / "stage1.ckpt") && waited() < 120)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ASSERT_TRUE(fs::exists(out / "stage1.ckpt")) << "no checkpoint after 120 s";
    std::vector<pid_t> ranks = RankPids(out);
    ASSERT_EQ(ranks.size(), 2u);
    ASSERT_EQ(kill(ranks.back(), SIGKILL), 0);
    const double killed_at = waited();
    int status = 0;
    while (waitpid(launcher, &status, WNOHANG) == 0 && waited() - killed_at < 60)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const bool ended = waitpid(launcher, &status, WNOHANG) != 0 || WIFEXITED(status) || WIFSIGNALED(status);
    if (!ended) kill(launcher, SIGKILL);
    ASSERT_TRUE(ended) << "the job still ran 60 s after a rank was killed";
    EXPECT_TRUE(WIFSIGNALED(status) || WEXITSTATUS(status) != 0) << "a job that lost a rank must not succeed";
    EXPECT_TRUE(RankPids(out).empty()) << "a rank outlived its job";
    EXPECT_FALSE(fs::exists(out / "appearance.json")) << "the killed job wrote a bundle";

    ASSERT_EQ(RunShell(Fit(1, out, stage1 + " --resume") + " > /dev/null"), 0);
    EXPECT_GE(ReadJson(out / "appearance.json")["metrics"]["stage1_resumed_from"].get<int>(), 25);
    ExpectBundlesWithin(dir / "whole", out, kRoundOff);
}

}  // namespace
