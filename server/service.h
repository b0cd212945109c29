// The gRPC services of groomlightd (Blobs, Captures, Jobs) over the stores and the job runner.
// Every call is authenticated from its bearer token (or, on loopback without a tokens file, as
// the single local principal), and a principal sees only its own captures and jobs: another's
// is NOT_FOUND, exactly as if it did not exist.
#pragma once

#include <atomic>
#include <mutex>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include "groomlight/v1/blobs.grpc.pb.h"
#include "groomlight/v1/captures.grpc.pb.h"
#include "groomlight/v1/jobs.grpc.pb.h"
#include "server/blob_store.h"
#include "server/capture_library.h"
#include "server/daemon_options.h"
#include "server/garbage_collector.h"
#include "server/job_runner.h"
#include "server/state_store.h"

namespace groomlight::server {

/// token -> principal; empty map with allow_local = the embedded loopback default.
struct Auth {
    std::map<std::string, std::string> principals;
    bool allow_local = false;
    /// Reads "TOKEN PRINCIPAL" lines ('#' comments); errors name the line.
    static StatusOr<Auth> FromTokensFile(const std::filesystem::path& path);
};

struct ServiceContext {
    StateStore* store = nullptr;
    BlobStore* blobs = nullptr;
    CaptureLibrary* captures = nullptr;
    JobRunner* runner = nullptr;
    GarbageCollector* gc = nullptr;  ///< none: CollectGarbage is UNIMPLEMENTED
    Auth auth;  ///< read and replaced (SIGHUP reloads the tokens file) under auth_mu
    mutable std::mutex auth_mu;
    Limits limits;
    std::atomic<int> open_streams{0};  ///< WatchJob and StreamJobLog in progress
    std::atomic<bool>* draining = nullptr;  ///< set on SIGTERM: new jobs are UNAVAILABLE, streams end
    /// Why the daemon serves read-only ("" when it does not): every change is UNAVAILABLE.
    std::string read_only;
    std::string version = "0.1.0";
};

std::unique_ptr<v1::Blobs::Service> MakeBlobsService(ServiceContext& ctx);
std::unique_ptr<v1::Captures::Service> MakeCapturesService(ServiceContext& ctx);
std::unique_ptr<v1::Jobs::Service> MakeJobsService(ServiceContext& ctx);

}  // namespace groomlight::server
