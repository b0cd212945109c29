// Running another program: its exit code and both outputs come back, a hang is killed at the
// deadline, and a program that does not exist is UNAVAILABLE (what --executor slurm checks).
#include "server/command.h"

#include <chrono>

#include <gtest/gtest.h>

namespace groomlight::server {
namespace {

TEST(RunCommand, ExitCodeAndBothOutputs) {
    auto r = RunCommand({"sh", "-c", "echo out; echo err >&2; exit 3"});
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->exit_code, 3);
    EXPECT_EQ(r->out, "out\n");
    EXPECT_EQ(r->err, "err\n");
    EXPECT_EQ(DescribeFailure({"sh"}, *r), "sh: exit code 3: err");
}

TEST(RunCommand, ArgumentsAreNotParsedByAShell) {
    auto r = RunCommand({"printf", "%s|", "a b", "$(id)", ";"});
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->out, "a b|$(id)|;|");
}

TEST(RunCommand, AHangIsKilledAtTheDeadlineAndAMissingProgramIsUnavailable) {
    const auto t0 = std::chrono::steady_clock::now();
    auto hang = RunCommand({"sleep", "30"}, 0.5);
    EXPECT_TRUE(absl::IsDeadlineExceeded(hang.status())) << hang.status();
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 10);
    auto missing = RunCommand({"groomlight-no-such-program"});
    EXPECT_TRUE(absl::IsUnavailable(missing.status())) << missing.status();
}

}  // namespace
}  // namespace groomlight::server
