// groomlightd: the GroomLight reconstruction daemon. Holds the stage-1 and stage-2 job queues in
// a state directory (SQLite job store, blob store, checkpoints, logs) and serves groomlight.v1
// over gRPC. See `groomlightd --help`.
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <fstream>
#include <functional>
#include <iostream>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "core/base/binary_reader.h"
#include "core/base/log.h"
#include "core/base/strings.h"
#include "core/base/version.h"
#include "server/daemon_flags.h"
#include "server/service.h"
#include "server/slurm_executor.h"

using namespace groomlight;
using namespace groomlight::server;
namespace fs = std::filesystem;

namespace {

bool IsLoopback(const std::string& address) {
    return address.rfind("127.", 0) == 0 || address.rfind("localhost:", 0) == 0 || address.rfind("[::1]:", 0) == 0 ||
        address.rfind("unix:", 0) == 0;
}

std::string ReadText(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// One daemon per state directory: the lock's descriptor, or -1 (said why).
int LockStateDir(const fs::path& root) {
    int lock_fd = ::open((root / "state.lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd >= 0 && ::flock(lock_fd, LOCK_EX | LOCK_NB) == 0) return lock_fd;
    std::cerr << "groomlightd: error: state directory '" << root.string()
              << "' is in use by another groomlightd (state.lock is held); stop it or use another --state-dir\n";
    return -1;
}

// Tokens, or loopback without authentication; anything else is refused.
StatusOr<Auth> MakeAuth(const DaemonFlags& f) {
    if (f.tls_cert.empty() != f.tls_key.empty())
        return absl::InvalidArgumentError("--tls-cert and --tls-key go together");
    for (const auto& [flag, path] : {std::pair{"--tls-cert", f.tls_cert}, std::pair{"--tls-key", f.tls_key}}) {
        if (path.empty()) continue;
        auto pem = ReadFileBytes(path, uint64_t{1} << 20);
        if (!pem.ok()) return Status(pem.status().code(), StrCat(flag, ": ", pem.status().message()));
        if (std::string_view(reinterpret_cast<const char*>(pem->data()), pem->size()).find("-----BEGIN ") ==
            std::string_view::npos)
            return absl::InvalidArgumentError(StrCat(flag, ": '", path, "' is not a PEM file"));
    }
    if (!f.tokens.empty()) return Auth::FromTokensFile(f.tokens);
    if (!IsLoopback(f.listen))
        return absl::InvalidArgumentError(
            StrCat("--listen ", f.listen, " is not loopback; give --tokens (and preferably --tls-cert/--tls-key)"));
    Auth auth;
    auth.allow_local = true;
    GetLogger("server")->warn(
        "no --tokens: serving on loopback ({}) without authentication, every caller is principal 'local'", f.listen);
    return auth;
}

// The gRPC server with the three services, health and reflection; `port` gets the bound port.
std::unique_ptr<grpc::Server> BuildServer(const DaemonFlags& f, const std::vector<grpc::Service*>& services, int& port,
                                          grpc::ResourceQuota& quota) {
    grpc::EnableDefaultHealthCheckService(true);
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
    grpc::ServerBuilder builder;
    std::shared_ptr<grpc::ServerCredentials> creds;
    if (!f.tls_cert.empty()) {
        grpc::SslServerCredentialsOptions ssl;
        ssl.pem_key_cert_pairs.push_back({ReadText(f.tls_key), ReadText(f.tls_cert)});
        creds = grpc::SslServerCredentials(ssl);
    } else {
        creds = grpc::InsecureServerCredentials();
    }
    builder.AddListeningPort(f.listen, creds, &port);
    builder.SetMaxReceiveMessageSize(int(f.limits.max_message_bytes));
    builder.SetMaxSendMessageSize(int(f.limits.max_message_bytes));
    // Sync streams pin a thread each: a bounded pool answers RESOURCE_EXHAUSTED past it.
    quota.SetMaxThreads(256);
    builder.SetResourceQuota(quota);
    builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);
    builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
    for (grpc::Service* s : services) builder.RegisterService(s);
    return builder.BuildAndStart();
}

// SIGTERM or SIGINT drains: health NOT_SERVING, new jobs refused, running fits stop at their
// next iteration (bounded by --drain-timeout-s), streams end.
// Waits for SIGTERM or SIGINT; each SIGHUP on the way calls `hangup` (the tokens reload).
int WaitForStop(sigset_t& sigs, const std::function<void()>& hangup) {
    int sig = 0;
    while (sigwait(&sigs, &sig) == 0 && sig == SIGHUP) hangup();
    return sig;
}

int Drain(int sig, sigset_t& sigs, std::atomic<bool>& draining, grpc::Server& server, JobRunner& runner,
          double drain_timeout_s) {
    auto log = GetLogger("server");
    log->info("signal {}: draining (health NOT_SERVING, new jobs refused, running fits stop at their next iteration)",
              sig);
    auto t0 = std::chrono::steady_clock::now();
    draining = true;
    server.GetHealthCheckService()->Shutdown();
    // A second signal while draining exits at once; the store stays consistent (every
    // transition is one transaction) and the next start recovers.
    std::thread second([&sigs, log] {
        int s2 = 0;
        while (sigwait(&sigs, &s2) == 0 && s2 == SIGHUP) {}
        log->warn("second signal {}: exiting now", s2);
        std::_Exit(1);
    });
    second.detach();
    std::atomic<bool> stopped{false};
    std::thread stopper([&] {
        runner.Stop();
        stopped = true;
    });
    server.Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
    // Fits stop at their next iteration; one that does not within the bound is abandoned (its
    // job is still RUNNING in the store, and the next start queues it again from its checkpoint).
    while (!stopped && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < drain_timeout_s)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (!stopped) {
        log->error("drain: fits did not stop within {} s; exiting, they resume on the next start", drain_timeout_s);
        std::_Exit(1);
    }
    stopper.join();
    log->info("drained in {:.2f} s", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    return 0;
}

}  // namespace

// The state directory's housekeeping while the daemon serves: partial uploads left untouched
// for `max_age` (Init removes those of before the start), checked a few times per max_age and
// at least hourly, and a garbage collection every `gc_every` (0: never).
class Janitor {
public:
    Janitor(BlobStore& blobs, std::chrono::seconds max_age, GarbageCollector& gc, std::chrono::seconds gc_every)
        : blobs_(blobs), max_age_(max_age), gc_(gc), gc_every_(gc_every), thread_([this] { Run(); }) {}
    ~Janitor() {
        {
            std::lock_guard lock(mu_);
            stop_ = true;
        }
        cv_.notify_all();
        thread_.join();
    }

private:
    void Run() {
        auto period = std::clamp<std::chrono::seconds>(max_age_ / 4, std::chrono::seconds(1), std::chrono::hours(1));
        if (gc_every_.count() > 0) period = std::min(period, gc_every_);
        auto next_gc = std::chrono::steady_clock::now() + gc_every_;
        std::unique_lock lock(mu_);
        while (!cv_.wait_for(lock, period, [this] { return stop_; })) {
            lock.unlock();
            if (int n = blobs_.ExpirePartials(max_age_); n > 0)
                GetLogger("server")->info("removed {} partial uploads untouched for {} s", n, max_age_.count());
            if (gc_every_.count() > 0 && std::chrono::steady_clock::now() >= next_gc) {
                if (auto r = gc_.Collect(false); !r.ok())
                    GetLogger("server")->error("garbage collection: {}", std::string(r.status().message()));
                next_gc = std::chrono::steady_clock::now() + gc_every_;
            }
            lock.lock();
        }
    }

    BlobStore& blobs_;
    const std::chrono::seconds max_age_;
    GarbageCollector& gc_;
    const std::chrono::seconds gc_every_;
    std::mutex mu_;
    std::condition_variable cv_;
    bool stop_ = false;
    std::thread thread_;  // last: it starts once the rest is built
};

// Why the daemon must serve read-only ("" when it need not): too little free space on the state
// disk to record anything, and it would fail every change half-way.
std::string ReadOnlyReason(const fs::path& root, int64_t min_free_mib) {
    struct statvfs vfs {};
    if (::statvfs(root.c_str(), &vfs) != 0) return "";
    const int64_t free_mib = int64_t(vfs.f_bavail) * int64_t(vfs.f_frsize) >> 20;
    if (free_mib >= min_free_mib) return "";
    return StrCat("the state disk has ", free_mib, " MiB free, under --min-free-mib ", min_free_mib,
                  "; free space and restart groomlightd");
}

// The stores, the job runner and the services on the locked state directory, until drained.
int Serve(DaemonFlags& f, const fs::path& root, const Auth& auth) {
    auto log = GetLogger("server");
    std::error_code ec;
    const std::string read_only = ReadOnlyReason(root, f.min_free_mib);
    if (!read_only.empty()) log->warn("serving read-only: {}", read_only);
    auto store = StateStore::Open(root / "jobs.sqlite", !read_only.empty());
    if (!store.ok()) {
        std::cerr << "groomlightd: error: " << store.status().message() << "\n";
        return 1;
    }
    BlobStore blobs(root, f.max_blob_mib << 20);
    const auto partial_max_age = std::chrono::seconds(int64_t(f.partial_upload_max_age_s));
    if (Status s = blobs.Init(partial_max_age); !s.ok()) {
        std::cerr << "groomlightd: error: " << s.message() << "\n";
        return 1;
    }
    fs::create_directories(root / "captures", ec);
    CaptureLibrary captures(root / "captures", blobs);
    f.runner.state_dir = root;
    if (f.runner.executor == "slurm") {
        if (Status s = CheckSlurmReachable(); !s.ok()) {
            std::cerr << "groomlightd: error: " << s.message() << "\n";
            return 1;
        }
    }
    JobRunner runner(**store, blobs, captures, f.runner);
    GarbageCollector gc(**store, blobs, captures, std::chrono::seconds(int64_t(f.blob_gc_min_age_s)));
    // Transitional states are fixed before anything is served.
    auto requeued = read_only.empty() ? runner.Recover() : StatusOr<int>(0);
    if (!requeued.ok()) {
        std::cerr << "groomlightd: error: recovery: " << requeued.status().message() << "\n";
        return 1;
    }
    if (*requeued > 0)
        log->info("recovery: {} interrupted jobs queued again; they resume from their checkpoints", *requeued);

    // Signals are taken by a dedicated thread (sigwait), never by an async handler.
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGTERM);
    sigaddset(&sigs, SIGINT);
    sigaddset(&sigs, SIGHUP);
    pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

    std::atomic<bool> draining{false};
    ServiceContext ctx;
    ctx.store = store->get();
    ctx.blobs = &blobs;
    ctx.captures = &captures;
    ctx.runner = &runner;
    ctx.gc = &gc;
    ctx.auth = auth;
    ctx.limits = f.limits;
    ctx.draining = &draining;
    ctx.read_only = read_only;
    auto blobs_svc = MakeBlobsService(ctx);
    auto captures_svc = MakeCapturesService(ctx);
    auto jobs_svc = MakeJobsService(ctx);
    int port = 0;
    grpc::ResourceQuota quota("groomlightd");
    std::unique_ptr<grpc::Server> server =
        BuildServer(f, {blobs_svc.get(), captures_svc.get(), jobs_svc.get()}, port, quota);
    if (!server || port == 0) {
        std::cerr << "groomlightd: error: cannot listen on " << f.listen << "\n";
        return 1;
    }
    for (const char* name : {"", "groomlight.v1.Blobs", "groomlight.v1.Captures", "groomlight.v1.Jobs"})
        server->GetHealthCheckService()->SetServingStatus(name, true);
    if (read_only.empty()) runner.Start();
    std::optional<Janitor> janitor;
    if (read_only.empty())
        janitor.emplace(blobs, partial_max_age, gc, std::chrono::seconds(int64_t(f.blob_gc_every_s)));
    if (!f.port_file.empty()) {
        std::string tmp = f.port_file + ".tmp";
        { std::ofstream(tmp) << port << "\n"; }
        fs::rename(tmp, f.port_file, ec);
    }
    log->info("groomlightd serving on port {} (state {}, {} stage-1 and {} stage-2 workers, {} executor{})", port,
              root.string(), f.runner.stage1_workers, f.runner.stage2_workers, f.runner.executor,
              f.tls_cert.empty() ? "" : ", TLS");
    auto reload_tokens = [&] {
        if (f.tokens.empty()) return log->warn("SIGHUP: there is no --tokens file to reload");
        auto fresh = Auth::FromTokensFile(f.tokens);
        if (!fresh.ok())
            return log->error("SIGHUP: tokens not reloaded, the previous ones stay: {}",
                              std::string(fresh.status().message()));
        std::lock_guard lock(ctx.auth_mu);
        ctx.auth = *fresh;
        log->info("SIGHUP: {} tokens reloaded from {}", ctx.auth.principals.size(), f.tokens);
    };
    const int sig = WaitForStop(sigs, reload_tokens);
    const int code = Drain(sig, sigs, draining, *server, runner, f.drain_timeout_s);
    return runner.fatal() ? 1 : code;
}

int main(int argc, char** argv) {
    // The daemon runs each fit attempt as `groomlightd fit-process SPEC` (server/fit_process.h).
    if (argc == 3 && std::string_view(argv[1]) == "fit-process") return FitProcessMain(argv[2]);
    CLI::App app{
        "groomlightd: the GroomLight reconstruction service. Fits stage 1 (physically based hair BSDF) and stage 2 "
        "(light-aware residual) of uploaded light-stage captures in durable job queues and serves them over gRPC "
        "(groomlight.v1: Blobs, Captures, Jobs; health and reflection). Use the `groomlight` client to upload, submit, "
        "watch and download."};
    DaemonFlags f;
    AddDaemonFlags(app, f);
    app.set_version_flag("--version", StrCat("groomlightd ", kVersion, " (git ", kGitDescribe, ")"));
    // CLI11 skips keys it does not know; a misspelt key must stop the start, naming its line.
    if (const std::string config = ConfigFileArgument(argc, argv); !config.empty()) {
        std::ifstream in(config);
        if (!in) {
            std::cerr << "groomlightd: error: --config '" << config << "': cannot be read\n";
            return 2;
        }
        if (Status s = CheckConfigKeys(app, in, StrCat("--config '", config, "'")); !s.ok()) {
            std::cerr << "groomlightd: error: " << s.message() << "\n";
            return 2;
        }
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : 2;  // --help is success; any bad flag is a usage error
    }
    if (!InitLogging(f.log_level)) {
        std::cerr << "groomlightd: error: --log-level: unknown level '" << f.log_level << "'\n";
        return 2;
    }
    auto log = GetLogger("server");
    if (f.runner.fit_memory_mib == 0)
        f.runner.fit_memory_mib = int64_t(::sysconf(_SC_PHYS_PAGES)) * ::sysconf(_SC_PAGE_SIZE) >> 20;
    if (f.limits.max_job_memory_mib == 0) f.limits.max_job_memory_mib = f.runner.fit_memory_mib;
    f.limits.threads_per_job = f.runner.threads_per_job;

    fs::path root = fs::absolute(f.state_dir);
    std::error_code ec;
    fs::create_directories(root, ec);
    if (ec) {
        std::cerr << "groomlightd: error: --state-dir '" << f.state_dir << "': " << ec.message() << "\n";
        return 2;
    }
    const int lock_fd = LockStateDir(root);
    if (lock_fd < 0) return 1;
    auto auth = MakeAuth(f);
    if (!auth.ok()) {
        std::cerr << "groomlightd: error: " << auth.status().message() << "\n";
        return 2;
    }

    const int code = Serve(f, root, *auth);
    ::close(lock_fd);
    return code;
}
