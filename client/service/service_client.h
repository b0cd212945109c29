// A groomlight.v1 client: connection and bearer token, resumable content-addressed upload of a
// capture folder, job submission, a Watch that reconnects without missing events, and
// digest-verified download of a job's artifacts. Used by the CLI and by the service tests.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "core/base/digest.h"
#include "core/base/status.h"
#include "groomlight/v1/blobs.grpc.pb.h"
#include "groomlight/v1/captures.grpc.pb.h"
#include "groomlight/v1/jobs.grpc.pb.h"

namespace groomlight::client {

struct ConnectOptions {
    std::string server = "127.0.0.1:50151";
    std::string token;  ///< bearer token ("" = none)
    std::string tls_ca;  ///< PEM file of the CA to trust ("" = plaintext)
};

struct UploadProgress {
    int64_t bytes_done = 0, bytes_total = 0, bytes_skipped = 0;  ///< skipped: already on the server
    int files_done = 0, files_total = 0;
    double elapsed_s = 0;
};

/// Files of a capture folder that travel (relative path, absolute path), sorted: everything but
/// truth/ (evaluation only) and preview/.
StatusOr<std::vector<std::pair<std::string, std::filesystem::path>>> CaptureFiles(const std::filesystem::path& dir);

Status FromGrpc(const grpc::Status& s);
/// A failed call as one sentence with the next step (no daemon at the address, a TLS mismatch,
/// a refused token); gRPC's own text goes to the debug log.
Status ExplainRpcError(const grpc::Status& s, const ConnectOptions& options);

class ServiceClient {
public:
    explicit ServiceClient(const ConnectOptions& options);

    /// Uploads the missing blobs of `dir` (resuming partial uploads), then creates the capture.
    StatusOr<v1::Capture> UploadCapture(const std::filesystem::path& dir,
                                        const std::function<void(const UploadProgress&)>& progress = {});
    /// One blob, resumable: continues at the server's committed size.
    Status UploadBlob(const std::filesystem::path& file, const ContentDigest& d,
                      const std::function<void(int64_t)>& sent = {});

    StatusOr<v1::ListCapturesResponse> ListCaptures(int page_size, const std::string& page_token);
    Status DeleteCapture(const std::string& name);
    Status DeleteJob(const std::string& name);
    StatusOr<v1::CollectGarbageResponse> CollectGarbage(bool dry_run);

    StatusOr<v1::Job> CreateJob(const v1::JobSpec& spec, const std::string& request_id, bool validate_only = false);
    StatusOr<v1::Job> GetJob(const std::string& name);
    StatusOr<v1::ListJobsResponse> ListJobs(int page_size, const std::string& page_token, v1::State state);
    /// Cancel, Pause, Resume or Retry by name ("cancel", ...).
    StatusOr<v1::Job> Control(const std::string& op, const std::string& name);

    /// Calls `on_event` for every event until the job ends (returns the final job). A dropped
    /// stream (UNAVAILABLE) reconnects with the last sequence seen, so no event is missed or
    /// repeated; `reconnects` counts them.
    StatusOr<v1::Job> Watch(const std::string& name, const std::function<void(const v1::JobEvent&)>& on_event,
                            int* reconnects = nullptr, int64_t after_sequence = 0);
    /// Log of an attempt (0 = current); `follow` streams until it ends.
    Status Logs(const std::string& name, int attempt, bool follow,
                const std::function<void(const std::string&)>& on_data);
    /// Writes every artifact under `out`, verifying each digest.
    Status Download(const v1::Job& job, const std::filesystem::path& out);
    Status ReadBlob(const ContentDigest& d, const std::filesystem::path& dest);

    v1::Blobs::Stub& blobs() { return *blobs_; }
    v1::Captures::Stub& captures() { return *captures_; }
    v1::Jobs::Stub& jobs() { return *jobs_; }
    /// A context carrying the bearer token.
    std::unique_ptr<grpc::ClientContext> Context(double deadline_s = 0) const;

private:
    Status FromGrpc(const grpc::Status& s) const { return ExplainRpcError(s, options_); }

    ConnectOptions options_;
    std::shared_ptr<grpc::Channel> channel_;
    std::unique_ptr<v1::Blobs::Stub> blobs_;
    std::unique_ptr<v1::Captures::Stub> captures_;
    std::unique_ptr<v1::Jobs::Stub> jobs_;
};

}  // namespace groomlight::client
