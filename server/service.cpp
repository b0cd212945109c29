#include "server/service.h"

#include <fstream>
#include <sstream>

#include "core/base/binary_reader.h"
#include "core/base/log.h"
#include "core/base/strings.h"
#include "core/pipeline/fit_config.h"
#include "core/pipeline/fit_estimate.h"

namespace groomlight::server {

namespace fs = std::filesystem;

namespace {

grpc::Status ToGrpc(const Status& s) {
    if (s.ok()) return grpc::Status::OK;
    return grpc::Status(grpc::StatusCode(int(s.code())), std::string(s.message()));
}

StatusOr<std::string> PrincipalOf(const ServiceContext& ctx, grpc::ServerContext* sc) {
    const auto& md = sc->client_metadata();
    auto it = md.find("authorization");
    std::lock_guard lock(ctx.auth_mu);
    if (ctx.auth.principals.empty()) {
        if (ctx.auth.allow_local) return std::string("local");
        return absl::UnauthenticatedError("this server has no tokens configured and is not on loopback");
    }
    if (it == md.end()) return absl::UnauthenticatedError("missing bearer token (--token or GROOMLIGHT_TOKEN)");
    std::string value(it->second.data(), it->second.size());
    const std::string prefix = "Bearer ";
    if (value.rfind(prefix, 0) != 0)
        return absl::UnauthenticatedError("authorization metadata must be 'Bearer <token>'");
    auto p = ctx.auth.principals.find(value.substr(prefix.size()));
    if (p == ctx.auth.principals.end()) return absl::UnauthenticatedError("unknown bearer token");
    return p->second;
}

#define GL_AUTH(principal)                                            \
    auto principal##_or = PrincipalOf(ctx_, sc);                      \
    if (!principal##_or.ok()) return ToGrpc(principal##_or.status()); \
    const std::string& principal = *principal##_or

// Changes are refused while the daemon serves read-only (a full state disk).
#define GL_WRITABLE()            \
    if (!ctx_.read_only.empty()) \
    return ToGrpc(absl::UnavailableError(StrCat("groomlightd is serving read-only: ", ctx_.read_only)))

#define GL_TRY(expr)                     \
    do {                                 \
        Status _s = (expr);              \
        if (!_s.ok()) return ToGrpc(_s); \
    } while (0)

// Held while a request makes stored blobs referenced, so that garbage collection waits for it.
std::shared_lock<std::shared_mutex> ReferenceGuard(ServiceContext& ctx) {
    return ctx.gc ? ctx.gc->ReferenceGuard() : std::shared_lock<std::shared_mutex>();
}

int PageSize(int requested, int max, Status& error) {
    if (requested < 0) {
        error = absl::InvalidArgumentError("page_size: must be >= 0");
        return 0;
    }
    if (requested == 0) return std::min(50, max);
    return std::min(requested, max);
}

// Jobs of other principals do not exist for the caller.
StatusOr<v1::Job> OwnedJob(StateStore& store, const std::string& principal, const std::string& name,
                           const std::string& field) {
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t id, ParseJobName(name, field));
    auto job = store.GetJob(id);
    if (!job.ok() || job->owner() != principal) return absl::NotFoundError(StrCat("job '", name, "' not found"));
    return job;
}

// A blob exists for a principal only when it is stored and the principal uploaded it or its
// captures and jobs reference it: nobody reads or probes another's blobs by digest.
bool Visible(const ServiceContext& ctx, const std::string& principal, const ContentDigest& d) {
    if (!ctx.blobs->Has(d)) return false;
    auto granted = ctx.store->HasBlobGrant(principal, d);
    return granted.ok() && *granted;
}

class BlobsService final : public v1::Blobs::Service {
public:
    explicit BlobsService(ServiceContext& ctx) : ctx_(ctx) {}

    grpc::Status GetCapabilities(grpc::ServerContext* sc, const v1::GetCapabilitiesRequest*,
                                 v1::Capabilities* out) override {
        GL_AUTH(principal);
        (void)principal;
        out->set_digest_function("sha256");
        out->set_recommended_chunk_bytes(ctx_.limits.chunk_bytes);
        out->set_max_blob_bytes(ctx_.blobs->max_blob_bytes());
        out->set_max_message_bytes(ctx_.limits.max_message_bytes);
        out->set_server_version(ctx_.version);
        return grpc::Status::OK;
    }

    grpc::Status FindMissingBlobs(grpc::ServerContext* sc, const v1::FindMissingBlobsRequest* req,
                                  v1::FindMissingBlobsResponse* out) override {
        GL_AUTH(principal);
        if (req->digests_size() > 10000) return ToGrpc(absl::ResourceExhaustedError("digests: at most 10000 per call"));
        for (int i = 0; i < req->digests_size(); ++i) {
            const v1::Digest& d = req->digests(i);
            if (!IsSha256Hex(d.hash()) || d.size_bytes() < 0)
                return ToGrpc(absl::InvalidArgumentError(
                    StrCat("digests[", i, "]: expected 64 lowercase hex digits and a size >= 0")));
            if (!Visible(ctx_, principal, {d.hash(), d.size_bytes()})) *out->add_missing() = d;
            else ctx_.blobs->Touch({d.hash(), d.size_bytes()});  // the client will not send it: keep it
        }
        return grpc::Status::OK;
    }

    grpc::Status CollectGarbage(grpc::ServerContext* sc, const v1::CollectGarbageRequest* req,
                                v1::CollectGarbageResponse* out) override {
        GL_AUTH(principal);
        GL_WRITABLE();
        if (!ctx_.gc) return ToGrpc(absl::UnimplementedError("this groomlightd runs no garbage collector"));
        auto r = ctx_.gc->Collect(req->dry_run());
        if (!r.ok()) return ToGrpc(r.status());
        GetLogger("server")->info("garbage collection asked by {}", principal);
        out->set_blobs_removed(r->blobs_removed);
        out->set_bytes_removed(r->bytes_removed);
        out->set_blobs_kept(r->blobs_kept);
        out->set_capture_folders_removed(r->capture_folders_removed);
        out->set_min_age_s(ctx_.gc->min_age().count());
        out->set_dry_run(r->dry_run);
        return grpc::Status::OK;
    }

    // Uploads are keyed by principal; a blob another principal stored must still be sent in full
    // (its bytes are verified, then the caller is granted the stored copy).
    grpc::Status Write(grpc::ServerContext* sc, grpc::ServerReader<v1::WriteRequest>* reader,
                       v1::WriteResponse* out) override {
        GL_AUTH(principal);
        GL_WRITABLE();
        v1::WriteRequest req;
        if (!reader->Read(&req)) return ToGrpc(absl::InvalidArgumentError("Write: empty stream"));
        ContentDigest d;
        std::string resource_key;
        GL_TRY(ParseBlobResource(req.resource_name(), d, &resource_key));
        const std::string key = UploadKey(principal, resource_key);
        if (d.size > ctx_.blobs->max_blob_bytes())
            return ToGrpc(absl::ResourceExhaustedError(
                StrCat("blob of ", d.size, " bytes exceeds the limit of ", ctx_.blobs->max_blob_bytes())));
        int64_t committed = ctx_.blobs->Committed(key);
        do {
            if (Visible(ctx_, principal, d)) {  // stored already, or a concurrent upload just finished it
                out->set_committed_size(d.size);
                return grpc::Status::OK;
            }
            bool finished = req.finish_write();
            if (!req.data().empty()) {
                auto c = ctx_.blobs->Append(key, d, req.write_offset(), req.data());
                finished |= absl::IsAlreadyExists(c.status());  // this principal's bytes, verified
                if (!c.ok() && !finished) return ToGrpc(c.status());
                if (c.ok()) committed = *c;
            }
            if (finished) {
                GL_TRY(ctx_.blobs->Finish(key, d));
                GL_TRY(ctx_.store->GrantBlobs(principal, {d}));
                out->set_committed_size(d.size);
                return grpc::Status::OK;
            }
        } while (reader->Read(&req));
        out->set_committed_size(committed);  // not finished: resumable from here
        return grpc::Status::OK;
    }

    grpc::Status QueryWriteStatus(grpc::ServerContext* sc, const v1::QueryWriteStatusRequest* req,
                                  v1::QueryWriteStatusResponse* out) override {
        GL_AUTH(principal);
        ContentDigest d;
        std::string resource_key;
        GL_TRY(ParseBlobResource(req->resource_name(), d, &resource_key));
        bool complete = Visible(ctx_, principal, d);
        out->set_complete(complete);
        out->set_committed_size(complete ? d.size : ctx_.blobs->Committed(UploadKey(principal, resource_key)));
        return grpc::Status::OK;
    }

    grpc::Status Read(grpc::ServerContext* sc, const v1::ReadRequest* req,
                      grpc::ServerWriter<v1::ReadResponse>* writer) override {
        GL_AUTH(principal);
        ContentDigest d;
        GL_TRY(ParseBlobResource(req->resource_name(), d, nullptr));
        if (!Visible(ctx_, principal, d))
            return ToGrpc(absl::NotFoundError(StrCat("blob ", req->resource_name(), " not found")));
        if (req->read_offset() < 0 || req->read_offset() > d.size)
            return ToGrpc(absl::OutOfRangeError(
                StrCat("read_offset ", req->read_offset(), " outside the blob's ", d.size, " bytes")));
        std::ifstream in(ctx_.blobs->PathOf(d), std::ios::binary);
        in.seekg(req->read_offset());
        int64_t left = d.size - req->read_offset();
        if (req->read_limit() > 0) left = std::min(left, req->read_limit());
        std::string buf;
        while (left > 0) {
            if (sc->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "client went away");
            buf.resize(size_t(std::min<int64_t>(left, ctx_.limits.chunk_bytes)));
            in.read(buf.data(), std::streamsize(buf.size()));
            if (in.gcount() != std::streamsize(buf.size())) return ToGrpc(absl::DataLossError("blob read failed"));
            v1::ReadResponse r;
            r.set_data(buf);
            if (!writer->Write(r)) return grpc::Status(grpc::StatusCode::CANCELLED, "client went away");
            left -= int64_t(buf.size());
        }
        return grpc::Status::OK;
    }

private:
    ServiceContext& ctx_;
};

class CapturesService final : public v1::Captures::Service {
public:
    explicit CapturesService(ServiceContext& ctx) : ctx_(ctx) {}

    grpc::Status CreateCapture(grpc::ServerContext* sc, const v1::CreateCaptureRequest* req,
                               v1::Capture* out) override {
        GL_AUTH(principal);
        GL_WRITABLE();
        auto referencing = ReferenceGuard(ctx_);
        const v1::CaptureManifest& m = req->manifest();
        if (m.files_size() > ctx_.limits.max_files_per_capture)
            return ToGrpc(absl::ResourceExhaustedError(StrCat(
                "manifest.files: ", m.files_size(), " files; the limit is ", ctx_.limits.max_files_per_capture)));
        GL_TRY(CheckManifest(m));
        std::string missing;
        int n_missing = 0;
        for (const v1::FileEntry& f : m.files())
            if (!Visible(ctx_, principal, {f.digest().hash(), f.digest().size_bytes()})) {
                if (n_missing++ < 3)
                    missing += StrCat(missing.empty() ? "" : ", ", f.path(), " (blobs/", f.digest().hash(), "/",
                                      f.digest().size_bytes(), ")");
            }
        if (n_missing > 0)
            return ToGrpc(absl::FailedPreconditionError(
                StrCat("MISSING_BLOB: ", n_missing, " files not uploaded: ", missing, n_missing > 3 ? ", ..." : "")));
        ContentDigest digest = CanonicalManifestDigest(m);
        const std::string name = "captures/" + digest.hash;
        // Content-addressed: a capture this principal already has was validated when it was made.
        if (auto existing = ctx_.store->GetCapture(principal, name); existing.ok()) {
            *out = *existing;
            return grpc::Status::OK;
        }
        auto dir = ctx_.captures->Materialise(m, digest);
        if (!dir.ok()) return ToGrpc(dir.status());
        GL_TRY(CaptureLibrary::Validate(*dir));
        v1::Capture c;
        c.set_name(name);
        c.mutable_manifest_digest()->set_hash(digest.hash);
        c.mutable_manifest_digest()->set_size_bytes(digest.size);
        c.set_total_bytes(digest.size);
        c.set_file_count(m.files_size());
        c.set_create_time_unix_ms(NowUnixMs());
        c.set_owner(principal);
        *c.mutable_manifest() = m;
        if (!req->validate_only()) GL_TRY(ctx_.store->PutCapture(c));
        *out = c;
        return grpc::Status::OK;
    }

    grpc::Status GetCapture(grpc::ServerContext* sc, const v1::GetCaptureRequest* req, v1::Capture* out) override {
        GL_AUTH(principal);
        auto c = ctx_.store->GetCapture(principal, req->name());
        if (!c.ok()) return ToGrpc(c.status());
        *out = *c;
        return grpc::Status::OK;
    }

    grpc::Status ListCaptures(grpc::ServerContext* sc, const v1::ListCapturesRequest* req,
                              v1::ListCapturesResponse* out) override {
        GL_AUTH(principal);
        Status err;
        int n = PageSize(req->page_size(), ctx_.limits.max_page_size, err);
        GL_TRY(err);
        auto list = ctx_.store->ListCaptures(principal, req->page_token(), n + 1);
        if (!list.ok()) return ToGrpc(list.status());
        for (int i = 0; i < int(list->size()) && i < n; ++i) {
            v1::Capture c = (*list)[size_t(i)];
            c.clear_manifest();
            *out->add_captures() = c;
        }
        if (int(list->size()) > n) out->set_next_page_token((*list)[size_t(n - 1)].name());
        return grpc::Status::OK;
    }

    grpc::Status DeleteCapture(grpc::ServerContext* sc, const v1::DeleteCaptureRequest* req,
                               v1::DeleteCaptureResponse*) override {
        GL_AUTH(principal);
        GL_WRITABLE();
        auto c = ctx_.store->GetCapture(principal, req->name());
        if (!c.ok()) return ToGrpc(c.status());
        auto active = ctx_.store->ActiveJobsOnCapture(principal, req->name());
        if (!active.ok()) return ToGrpc(active.status());
        if (*active > 0)
            return ToGrpc(
                absl::FailedPreconditionError(StrCat(req->name(), " is used by ", *active, " unfinished jobs")));
        GL_TRY(ctx_.store->DeleteCapture(principal, req->name()));
        return grpc::Status::OK;
    }

private:
    ServiceContext& ctx_;
};

// The job's estimated cost (fit_estimate.h) against the daemon's limits: RESOURCE_EXHAUSTED
// with the estimate and the limit, so that a job which cannot fit never holds a worker.
Status CheckJobCost(ServiceContext& ctx, const v1::Capture& capture_row, const pipeline::FitConfig& config, int stage) {
    if (!ctx.captures) return Status();
    ContentDigest digest{capture_row.manifest_digest().hash(), capture_row.manifest_digest().size_bytes()};
    GROOMLIGHT_ASSIGN_OR_RETURN(std::filesystem::path dir, ctx.captures->Materialise(capture_row.manifest(), digest));
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Capture capture, capture::LoadCapture(dir));
    GROOMLIGHT_ASSIGN_OR_RETURN(pipeline::SceneExtent extent, pipeline::MeasureSceneExtent(capture));
    const pipeline::FitEstimate e = pipeline::EstimateJob(capture, extent, config, stage);
    const Limits& l = ctx.limits;
    const double limit_bytes = double(l.max_job_memory_mib) * (1 << 20);
    if (l.max_job_memory_mib > 0 && e.peak_bytes() > limit_bytes)
        return absl::ResourceExhaustedError(StrCat("spec.config_json: stage ", stage, " is estimated to need ",
                                                   e.Describe(), "; the daemon's limit is ",
                                                   pipeline::FormatBytes(limit_bytes),
                                                   " (--max-job-memory-mib). Lower cache_spp, the volume sizes "
                                                   "or the stage-2 degrees, or use fewer frames"));
    if (l.max_job_core_hours > 0 && e.core_seconds > l.max_job_core_hours * 3600)
        return absl::ResourceExhaustedError(
            StrCat("spec.config_json: stage ", stage, " is estimated to need ", e.Describe(),
                   "; the daemon's limit is ", l.max_job_core_hours,
                   " core-hours (--max-job-core-hours). Lower iterations, cache_spp or the "
                   "render spp"));
    return Status();
}

// The one admission check of a job: its spec, its configuration (parsed as the worker will),
// its capture and dependency, and the principal's queue limit. Returns the state it starts in.
StatusOr<v1::State> AdmitJob(ServiceContext& ctx, const std::string& principal, const v1::JobSpec& spec) {
    if (spec.stage() != v1::STAGE_1 && spec.stage() != v1::STAGE_2)
        return absl::InvalidArgumentError("spec.stage: STAGE_1 or STAGE_2");
    if (spec.max_attempts() < 0 || spec.max_attempts() > 100)
        return absl::InvalidArgumentError("spec.max_attempts: 0 (default) to 100");
    if (spec.config_json().size() > 65536) return absl::ResourceExhaustedError("spec.config_json: at most 64 KiB");
    auto capture_row = ctx.store->GetCapture(principal, spec.capture());
    if (!capture_row.ok())
        return absl::InvalidArgumentError(
            StrCat("spec.capture: '", spec.capture(), "' not found (create it with CreateCapture)"));
    pipeline::FitConfig config;
    if (!spec.config_json().empty())
        GROOMLIGHT_RETURN_IF_ERROR(pipeline::ApplyFitConfigText(spec.config_json(), "spec.config_json", config));
    GROOMLIGHT_RETURN_IF_ERROR(CheckJobCost(ctx, *capture_row, config, spec.stage() == v1::STAGE_1 ? 1 : 2));
    v1::State initial = v1::QUEUED;
    if (spec.stage() == v1::STAGE_2) {
        if (spec.depends_on_size() != 1)
            return absl::InvalidArgumentError("spec.depends_on: a stage-2 job depends on exactly one stage-1 job");
        auto dep = OwnedJob(*ctx.store, principal, spec.depends_on(0), "spec.depends_on[0]");
        if (!dep.ok()) return absl::InvalidArgumentError(StrCat("spec.depends_on[0]: ", dep.status().message()));
        if (dep->spec().stage() != v1::STAGE_1)
            return absl::InvalidArgumentError("spec.depends_on[0]: not a stage-1 job");
        if (dep->spec().capture() != spec.capture())
            return absl::InvalidArgumentError("spec.depends_on[0]: fitted another capture");
        if (dep->state() == v1::FAILED || dep->state() == v1::CANCELLED)
            return absl::FailedPreconditionError(
                StrCat("spec.depends_on[0]: ", dep->name(), " is ", v1::State_Name(dep->state())));
        if (dep->state() != v1::SUCCEEDED) initial = v1::WAITING_DEPENDENCY;
    } else if (spec.depends_on_size() != 0) {
        return absl::InvalidArgumentError("spec.depends_on: stage-1 jobs depend on nothing");
    }
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t queued, ctx.store->CountQueued(principal));
    if (queued >= ctx.limits.max_queued_jobs_per_principal)
        return absl::ResourceExhaustedError(StrCat("principal:", principal, " has ", queued,
                                                   " queued jobs; the limit is ",
                                                   ctx.limits.max_queued_jobs_per_principal));
    return initial;
}

// Holds one of the daemon's stream slots for as long as a long-lived stream lasts.
class StreamSlot {
public:
    explicit StreamSlot(ServiceContext& ctx) : ctx_(ctx), count_(++ctx.open_streams) {}
    ~StreamSlot() { --ctx_.open_streams; }
    StreamSlot(const StreamSlot&) = delete;
    StreamSlot& operator=(const StreamSlot&) = delete;
    Status Check() const {
        if (count_ <= ctx_.limits.max_streams) return Status();
        return absl::ResourceExhaustedError(StrCat(count_ - 1, " watch and log streams are open; the limit is ",
                                                   ctx_.limits.max_streams, " (--max-streams): retry later"));
    }

private:
    ServiceContext& ctx_;
    int count_;
};

class JobsService final : public v1::Jobs::Service {
public:
    explicit JobsService(ServiceContext& ctx) : ctx_(ctx) {}

    grpc::Status CreateJob(grpc::ServerContext* sc, const v1::CreateJobRequest* req, v1::Job* out) override {
        GL_AUTH(principal);
        GL_WRITABLE();
        if (ctx_.draining && ctx_.draining->load())
            return ToGrpc(absl::UnavailableError("server is shutting down; retry later"));
        auto referencing = ReferenceGuard(ctx_);
        const v1::JobSpec& spec = req->spec();
        auto initial = AdmitJob(ctx_, principal, spec);
        if (!initial.ok()) return ToGrpc(initial.status());
        v1::Job job;
        *job.mutable_spec() = spec;
        if (spec.max_attempts() == 0) job.mutable_spec()->set_max_attempts(3);  // the effective value is reported back
        job.set_state(*initial);
        job.set_owner(principal);
        job.set_create_time_unix_ms(NowUnixMs());
        if (req->validate_only()) {
            *out = job;
            return grpc::Status::OK;
        }
        bool existed = false;
        auto created = ctx_.store->CreateJob(job, req->request_id(), &existed);
        if (!created.ok()) return ToGrpc(created.status());
        if (!existed) {
            GetLogger("server")->info("{} created by {} (stage {}, {})", created->name(), principal, int(spec.stage()),
                                      spec.capture());
            ctx_.runner->Notify();
        }
        *out = *created;
        return grpc::Status::OK;
    }

    grpc::Status GetJob(grpc::ServerContext* sc, const v1::GetJobRequest* req, v1::Job* out) override {
        GL_AUTH(principal);
        auto job = OwnedJob(*ctx_.store, principal, req->name(), "name");
        if (!job.ok()) return ToGrpc(job.status());
        *out = *job;
        return grpc::Status::OK;
    }

    grpc::Status ListJobs(grpc::ServerContext* sc, const v1::ListJobsRequest* req, v1::ListJobsResponse* out) override {
        GL_AUTH(principal);
        Status err;
        int n = PageSize(req->page_size(), ctx_.limits.max_page_size, err);
        GL_TRY(err);
        int64_t after = 0;
        if (!req->page_token().empty()) {
            auto id = ParseJobName(req->page_token(), "page_token");
            if (!id.ok()) return ToGrpc(id.status());
            after = *id;
        }
        auto list = ctx_.store->ListJobs(principal, after, n + 1, req->state());
        if (!list.ok()) return ToGrpc(list.status());
        for (int i = 0; i < int(list->size()) && i < n; ++i) *out->add_jobs() = (*list)[size_t(i)];
        if (int(list->size()) > n) out->set_next_page_token((*list)[size_t(n - 1)].name());
        return grpc::Status::OK;
    }

    grpc::Status CancelJob(grpc::ServerContext* sc, const v1::JobNameRequest* req, v1::Job* out) override {
        return Control(sc, req, out, &JobRunner::Cancel);
    }
    grpc::Status PauseJob(grpc::ServerContext* sc, const v1::JobNameRequest* req, v1::Job* out) override {
        return Control(sc, req, out, &JobRunner::Pause);
    }
    grpc::Status ResumeJob(grpc::ServerContext* sc, const v1::JobNameRequest* req, v1::Job* out) override {
        return Control(sc, req, out, &JobRunner::Resume);
    }
    grpc::Status RetryJob(grpc::ServerContext* sc, const v1::JobNameRequest* req, v1::Job* out) override {
        return Control(sc, req, out, &JobRunner::Retry);
    }

    grpc::Status DeleteJob(grpc::ServerContext* sc, const v1::JobNameRequest* req, v1::DeleteJobResponse*) override {
        GL_AUTH(principal);
        GL_WRITABLE();
        auto job = OwnedJob(*ctx_.store, principal, req->name(), "name");
        if (!job.ok()) return ToGrpc(job.status());
        if (!IsTerminal(job->state()))
            return ToGrpc(
                absl::FailedPreconditionError(StrCat(req->name(), " is ", v1::State_Name(job->state()),
                                                     "; cancel it first (groomlight jobs cancel ", req->name(), ")")));
        auto dependents = ctx_.store->ActiveDependents(principal, req->name());
        if (!dependents.ok()) return ToGrpc(dependents.status());
        if (*dependents > 0)
            return ToGrpc(absl::FailedPreconditionError(StrCat(req->name(), " is the input of ", *dependents,
                                                               " unfinished jobs; delete or cancel them first")));
        const int64_t id = *ParseJobName(req->name(), "name");
        GL_TRY(ctx_.store->DeleteJob(id));
        ctx_.runner->ForgetJob(id);
        return grpc::Status::OK;
    }

    grpc::Status WaitJob(grpc::ServerContext* sc, const v1::WaitJobRequest* req, v1::Job* out) override {
        GL_AUTH(principal);
        auto deadline =
            std::chrono::steady_clock::now() + std::chrono::duration<double>(std::clamp(req->timeout_s(), 0.0, 60.0));
        while (true) {
            auto job = OwnedJob(*ctx_.store, principal, req->name(), "name");
            if (!job.ok()) return ToGrpc(job.status());
            *out = *job;
            if (IsTerminal(job->state()) || std::chrono::steady_clock::now() >= deadline || sc->IsCancelled() ||
                ctx_.runner->stopping())
                return grpc::Status::OK;
            ctx_.runner->WaitForEvent(0.1);
        }
    }

    // Sync streaming handlers wait in 100 ms slices and check both the client and the server's
    // stop flag, so that neither a dropped client nor a shutdown can leave them hanging.
    grpc::Status WatchJob(grpc::ServerContext* sc, const v1::WatchJobRequest* req,
                          grpc::ServerWriter<v1::JobEvent>* writer) override {
        GL_AUTH(principal);
        StreamSlot slot(ctx_);
        GL_TRY(slot.Check());
        auto job = OwnedJob(*ctx_.store, principal, req->name(), "name");
        if (!job.ok()) return ToGrpc(job.status());
        const int64_t id = *ParseJobName(req->name(), "name");
        v1::JobEvent first;  // sequence 0: the snapshot, not a stored event
        first.set_time_unix_ms(NowUnixMs());
        *first.mutable_job() = *job;
        if (!writer->Write(first)) return grpc::Status(grpc::StatusCode::CANCELLED, "client went away");
        int64_t last = std::max<int64_t>(0, req->after_sequence());
        auto last_write = std::chrono::steady_clock::now();
        while (true) {
            if (sc->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "client went away");
            auto events = ctx_.store->EventsAfter(id, last, 100);
            if (!events.ok()) return ToGrpc(events.status());
            for (const v1::JobEvent& e : *events) {
                if (!writer->Write(e)) return grpc::Status(grpc::StatusCode::CANCELLED, "client went away");
                last = e.sequence();
                last_write = std::chrono::steady_clock::now();
            }
            if (!events->empty()) continue;
            auto now_job = ctx_.store->GetJob(id);
            if (!now_job.ok()) return ToGrpc(now_job.status());
            if (IsTerminal(now_job->state())) {
                // Terminal and no events left after one more look: the stream is complete.
                auto tail = ctx_.store->EventsAfter(id, last, 100);
                if (tail.ok() && tail->empty()) return grpc::Status::OK;
                continue;
            }
            if ((ctx_.draining && ctx_.draining->load()) || ctx_.runner->stopping())
                return grpc::Status(grpc::StatusCode::UNAVAILABLE,
                                    "server shutting down; reconnect with after_sequence");
            if (std::chrono::duration<double>(std::chrono::steady_clock::now() - last_write).count() >=
                ctx_.limits.heartbeat_s) {
                v1::JobEvent hb;
                hb.set_time_unix_ms(NowUnixMs());
                hb.mutable_heartbeat();
                if (!writer->Write(hb)) return grpc::Status(grpc::StatusCode::CANCELLED, "client went away");
                last_write = std::chrono::steady_clock::now();
            }
            ctx_.runner->WaitForEvent(0.1);
        }
    }

    grpc::Status StreamJobLog(grpc::ServerContext* sc, const v1::StreamJobLogRequest* req,
                              grpc::ServerWriter<v1::LogChunk>* writer) override {
        GL_AUTH(principal);
        StreamSlot slot(ctx_);
        GL_TRY(slot.Check());
        auto job = OwnedJob(*ctx_.store, principal, req->name(), "name");
        if (!job.ok()) return ToGrpc(job.status());
        const int64_t id = *ParseJobName(req->name(), "name");
        int attempt = req->attempt() > 0 ? req->attempt() : job->attempt();
        if (attempt > job->attempt())
            return ToGrpc(absl::OutOfRangeError(StrCat("attempt ", attempt, ": the job has had ", job->attempt())));
        fs::path path = ctx_.runner->LogPath(id, attempt);
        int64_t offset = std::max<int64_t>(0, req->offset());
        while (true) {
            if (sc->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "client went away");
            std::ifstream in(path, std::ios::binary);
            if (in) {
                in.seekg(0, std::ios::end);
                int64_t size = in.tellg();
                if (offset < size) {
                    in.seekg(offset);
                    std::string buf(size_t(std::min<int64_t>(size - offset, ctx_.limits.chunk_bytes)), '\0');
                    in.read(buf.data(), std::streamsize(buf.size()));
                    v1::LogChunk chunk;
                    chunk.set_offset(offset);
                    chunk.set_data(buf);
                    if (!writer->Write(chunk)) return grpc::Status(grpc::StatusCode::CANCELLED, "client went away");
                    offset += int64_t(buf.size());
                    continue;
                }
            }
            auto now_job = ctx_.store->GetJob(id);
            bool attempt_over = !now_job.ok() || now_job->attempt() != attempt || IsTerminal(now_job->state()) ||
                now_job->state() == v1::PAUSED || now_job->state() == v1::QUEUED;
            if (!req->follow() || attempt_over) return grpc::Status::OK;
            if ((ctx_.draining && ctx_.draining->load()) || ctx_.runner->stopping())
                return grpc::Status(grpc::StatusCode::UNAVAILABLE, "server shutting down; reconnect at the offset");
            ctx_.runner->WaitForEvent(0.1);
        }
    }

private:
    grpc::Status Control(grpc::ServerContext* sc, const v1::JobNameRequest* req, v1::Job* out,
                         StatusOr<v1::Job> (JobRunner::*op)(int64_t)) {
        GL_AUTH(principal);
        GL_WRITABLE();
        auto job = OwnedJob(*ctx_.store, principal, req->name(), "name");
        if (!job.ok()) return ToGrpc(job.status());
        auto r = (ctx_.runner->*op)(*ParseJobName(req->name(), "name"));
        if (!r.ok()) return ToGrpc(r.status());
        *out = *r;
        return grpc::Status::OK;
    }

    ServiceContext& ctx_;
};

}  // namespace

StatusOr<Auth> Auth::FromTokensFile(const fs::path& path) {
    auto bytes = ReadFileBytes(path, uint64_t{16} << 20);
    if (!bytes.ok()) return Annotate(bytes.status(), "--tokens: ");
    std::istringstream in(std::string(bytes->begin(), bytes->end()));
    Auth a;
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
        ++n;
        if (line.empty() || line[0] == '#') continue;
        std::istringstream ss(line);
        std::string token, principal, extra;
        ss >> token >> principal;
        if (token.empty() || principal.empty() || (ss >> extra))
            return absl::InvalidArgumentError(
                StrCat("--tokens '", path.string(), "' line ", n, ": expected 'TOKEN PRINCIPAL'"));
        if (token.size() < 16)
            return absl::InvalidArgumentError(
                StrCat("--tokens '", path.string(), "' line ", n, ": tokens must have at least 16 characters"));
        if (!a.principals.emplace(token, principal).second)
            return absl::InvalidArgumentError(
                StrCat("--tokens '", path.string(), "' line ", n, ": this token appears on an earlier line"));
    }
    if (a.principals.empty()) return absl::InvalidArgumentError(StrCat("--tokens '", path.string(), "': no tokens"));
    return a;
}

std::unique_ptr<v1::Blobs::Service> MakeBlobsService(ServiceContext& ctx) {
    return std::make_unique<BlobsService>(ctx);
}
std::unique_ptr<v1::Captures::Service> MakeCapturesService(ServiceContext& ctx) {
    return std::make_unique<CapturesService>(ctx);
}
std::unique_ptr<v1::Jobs::Service> MakeJobsService(ServiceContext& ctx) { return std::make_unique<JobsService>(ctx); }

}  // namespace groomlight::server
