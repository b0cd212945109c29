#include "server/command.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include "core/base/strings.h"

extern char** environ;

namespace groomlight::server {

StatusOr<pid_t> SpawnWithDefaultSignals(const std::vector<std::string>& argv, const posix_spawn_file_actions_t* fa) {
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    sigset_t none, defaults;
    sigemptyset(&none);
    sigemptyset(&defaults);
    for (int sig : {SIGTERM, SIGINT, SIGPIPE}) sigaddset(&defaults, sig);
    posix_spawnattr_setsigmask(&attr, &none);
    posix_spawnattr_setsigdefault(&attr, &defaults);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    pid_t pid = 0;
    const int rc = posix_spawnp(&pid, argv.at(0).c_str(), fa, &attr, args.data(), environ);
    posix_spawnattr_destroy(&attr);
    if (rc != 0) return absl::UnavailableError(StrCat("cannot start '", argv[0], "': ", std::strerror(rc)));
    return pid;
}

namespace {

// Reads both pipes to their ends; false (the child killed) past the deadline.
bool Drain(int out_fd, int err_fd, pid_t pid, CommandOutput& output, double timeout_s) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    pollfd fds[2] = {{out_fd, POLLIN, 0}, {err_fd, POLLIN, 0}};
    std::string* sinks[2] = {&output.out, &output.err};
    int open_fds = 2;
    char buf[4096];
    while (open_fds > 0) {
        if (std::chrono::steady_clock::now() > deadline) {
            ::kill(pid, SIGKILL);
            return false;
        }
        if (::poll(fds, 2, 100) <= 0) continue;
        for (int i = 0; i < 2; ++i) {
            if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
            ssize_t n = ::read(fds[i].fd, buf, sizeof buf);
            if (n < 0 && errno == EINTR) continue;
            if (n > 0 && sinks[i]->size() < (size_t{1} << 20)) sinks[i]->append(buf, size_t(n));
            if (n <= 0) fds[i].fd = -1, --open_fds;
        }
    }
    return true;
}

}  // namespace

StatusOr<CommandOutput> RunCommand(const std::vector<std::string>& argv, double timeout_s) {
    int out[2], err[2];
    if (::pipe2(out, O_CLOEXEC) != 0) return absl::ResourceExhaustedError(StrCat("pipe: ", std::strerror(errno)));
    if (::pipe2(err, O_CLOEXEC) != 0) {
        ::close(out[0]), ::close(out[1]);
        return absl::ResourceExhaustedError(StrCat("pipe: ", std::strerror(errno)));
    }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    posix_spawn_file_actions_adddup2(&fa, err[1], 2);
    auto pid = SpawnWithDefaultSignals(argv, &fa);
    posix_spawn_file_actions_destroy(&fa);
    ::close(out[1]), ::close(err[1]);
    CommandOutput output;
    const bool finished = pid.ok() && Drain(out[0], err[0], *pid, output, timeout_s);
    ::close(out[0]), ::close(err[0]);
    if (!pid.ok()) return pid.status();
    int status = 0;
    while (::waitpid(*pid, &status, 0) < 0 && errno == EINTR) {}
    if (!finished) return absl::DeadlineExceededError(StrCat("'", argv[0], "' took over ", timeout_s, " s; killed"));
    output.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return output;
}

std::string DescribeFailure(const std::vector<std::string>& argv, const CommandOutput& output) {
    const std::string first = output.err.substr(0, output.err.find('\n'));
    return StrCat(argv.at(0), ": exit code ", output.exit_code, first.empty() ? "" : ": ", first);
}

}  // namespace groomlight::server
