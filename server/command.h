// Running another program from the daemon: the fit process it spawns, and the scheduler's
// commands (sbatch, squeue, scancel) whose output it reads.
#pragma once

#include <spawn.h>
#include <sys/types.h>

#include <string>
#include <vector>

#include "core/base/status.h"

namespace groomlight::server {

/// posix_spawnp of argv[0] with the signal mask cleared and SIGTERM, SIGINT and SIGPIPE at their
/// default actions (the daemon blocks SIGTERM for its signal thread; a child must get it).
StatusOr<pid_t> SpawnWithDefaultSignals(const std::vector<std::string>& argv, const posix_spawn_file_actions_t* fa);

struct CommandOutput {
    int exit_code = 0;  ///< 128 + the signal when one ended it
    std::string out, err;
};

/// Runs argv (no shell) to its end and returns what it printed; DEADLINE_EXCEEDED (after killing
/// it) past `timeout_s`, UNAVAILABLE when it cannot start (not installed).
StatusOr<CommandOutput> RunCommand(const std::vector<std::string>& argv, double timeout_s = 60);

/// "name: exit code N: first line of stderr", for errors about a command that failed.
std::string DescribeFailure(const std::vector<std::string>& argv, const CommandOutput& output);

}  // namespace groomlight::server
