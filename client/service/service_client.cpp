#include "client/service/service_client.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include "core/base/binary_reader.h"
#include "core/base/log.h"
#include "core/base/strings.h"

namespace groomlight::client {

namespace fs = std::filesystem;

Status FromGrpc(const grpc::Status& s) {
    if (s.ok()) return Status();
    return Status(absl::StatusCode(int(s.error_code())), s.error_message());
}

namespace {

bool Mentions(std::string text, std::string_view what) {
    std::transform(text.begin(), text.end(), text.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return text.find(what) != std::string::npos;
}

}  // namespace

Status ExplainRpcError(const grpc::Status& s, const ConnectOptions& options) {
    if (s.ok()) return Status();
    GetLogger("client")->debug("{}: gRPC status {}: {}", options.server, int(s.error_code()), s.error_message());
    const std::string& m = s.error_message();
    const std::string& at = options.server;
    switch (s.error_code()) {
        case grpc::StatusCode::UNAVAILABLE:
            if (Mentions(m, "ssl") || Mentions(m, "handshake") || Mentions(m, "certificate"))
                return absl::UnavailableError(
                    StrCat("the TLS handshake with ", at, " failed: ",
                           options.tls_ca.empty()
                               ? "the server uses TLS; pass --tls-ca with the CA that signed its certificate"
                               : StrCat("the server's certificate is not signed by --tls-ca ", options.tls_ca,
                                        ", or the server does not use TLS"),
                           " (--log-level debug shows gRPC's message)"));
            if (Mentions(m, "socket closed") || Mentions(m, "connection reset") || Mentions(m, "end of tcp stream"))
                return absl::UnavailableError(
                    StrCat("the connection to ", at, " was closed",
                           options.tls_ca.empty() ? " (does the server use TLS? pass --tls-ca)" : "",
                           "; --log-level debug shows gRPC's message"));
            if (Mentions(m, "failed to connect") || Mentions(m, "connection refused") || Mentions(m, "dns resolution"))
                return absl::UnavailableError(StrCat("no groomlightd answers at ", at,
                                                     ": start one with `groomlightd --state-dir DIR --listen ", at,
                                                     "`, or pass --server HOST:PORT"));
            return absl::UnavailableError(StrCat("groomlightd at ", at, " is unavailable: ", m));
        case grpc::StatusCode::UNAUTHENTICATED:
            return absl::UnauthenticatedError(StrCat(at, " refused the credentials (", m,
                                                     "): pass --token or set GROOMLIGHT_TOKEN to a token of the "
                                                     "daemon's --tokens file"));
        case grpc::StatusCode::DEADLINE_EXCEEDED:
            return absl::DeadlineExceededError(StrCat("groomlightd at ", at, " did not answer in time: ", m));
        default: return FromGrpc(s);
    }
}

// The files a capture folder uploads: regular files (through links that stay inside the folder),
// except hidden ones and the truth and preview folders; a link leaving the folder is an error.
StatusOr<std::vector<std::pair<std::string, fs::path>>> CaptureFiles(const fs::path& dir) {
    std::vector<std::pair<std::string, fs::path>> out;
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(dir, ec); it != fs::recursive_directory_iterator();
         it.increment(ec)) {
        if (ec) break;
        std::string rel = fs::relative(it->path(), dir).generic_string();
        const bool hidden = it->path().filename().string().rfind('.', 0) == 0;
        if (it->is_directory() && (rel == "truth" || rel == "preview" || hidden)) {
            it.disable_recursion_pending();
            continue;
        }
        if (hidden || !it->is_regular_file()) continue;
        if (!PathIsInside(dir, it->path()))
            return absl::InvalidArgumentError(
                StrCat("capture '", dir.string(), "': '", rel, "' is a link to outside the capture folder"));
        out.emplace_back(rel, it->path());
    }
    if (ec) return absl::PermissionDeniedError(StrCat("capture '", dir.string(), "': ", ec.message()));
    std::sort(out.begin(), out.end());
    return out;
}

ServiceClient::ServiceClient(const ConnectOptions& options) : options_(options) {
    std::shared_ptr<grpc::ChannelCredentials> creds;
    if (!options.tls_ca.empty()) {
        std::ifstream in(options.tls_ca);
        std::stringstream ss;
        ss << in.rdbuf();
        grpc::SslCredentialsOptions ssl;
        ssl.pem_root_certs = ss.str();
        creds = grpc::SslCredentials(ssl);
    } else {
        creds = grpc::InsecureChannelCredentials();
    }
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(16 << 20);
    args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, 30000);
    channel_ = grpc::CreateCustomChannel(options.server, creds, args);
    blobs_ = v1::Blobs::NewStub(channel_);
    captures_ = v1::Captures::NewStub(channel_);
    jobs_ = v1::Jobs::NewStub(channel_);
}

std::unique_ptr<grpc::ClientContext> ServiceClient::Context(double deadline_s) const {
    auto c = std::make_unique<grpc::ClientContext>();
    if (!options_.token.empty()) c->AddMetadata("authorization", "Bearer " + options_.token);
    if (deadline_s > 0)
        c->set_deadline(
            std::chrono::system_clock::now() +
            std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::duration<double>(deadline_s)));
    return c;
}

Status ServiceClient::UploadBlob(const fs::path& file, const ContentDigest& d,
                                 const std::function<void(int64_t)>& sent) {
    // A stable upload id per blob, so an interrupted upload resumes from another process too.
    const std::string resource = StrCat("uploads/r", d.hash.substr(0, 32), "/blobs/", d.hash, "/", d.size);
    for (int tries = 0; tries < 5; ++tries) {
        v1::QueryWriteStatusRequest q;
        q.set_resource_name(resource);
        v1::QueryWriteStatusResponse qs;
        auto qc = Context(30);
        grpc::Status st = blobs_->QueryWriteStatus(qc.get(), q, &qs);
        if (!st.ok()) return FromGrpc(st);
        if (qs.complete()) {
            if (sent) sent(d.size);
            return Status();
        }
        int64_t offset = qs.committed_size();
        std::ifstream in(file, std::ios::binary);
        if (!in) return absl::NotFoundError(StrCat("'", file.string(), "': cannot open"));
        in.seekg(offset);
        auto wc = Context();
        v1::WriteResponse resp;
        auto writer = blobs_->Write(wc.get(), &resp);
        std::string buf(1 << 20, '\0');
        bool first = true;
        bool broken = false;
        while (true) {
            int64_t n = std::min<int64_t>(int64_t(buf.size()), d.size - offset);
            v1::WriteRequest w;
            if (first) w.set_resource_name(resource);
            first = false;
            w.set_write_offset(offset);
            if (n > 0) {
                in.read(buf.data(), std::streamsize(n));
                if (in.gcount() != n)
                    return absl::DataLossError(StrCat("'", file.string(), "' changed while uploading"));
                w.set_data(buf.data(), size_t(n));
            }
            offset += n;
            w.set_finish_write(offset == d.size);
            if (!writer->Write(w)) {
                broken = true;
                break;
            }
            if (sent) sent(offset);
            if (offset == d.size) break;
        }
        writer->WritesDone();
        grpc::Status fs_ = writer->Finish();
        if (fs_.ok() && !broken) return Status();
        if (fs_.error_code() != grpc::StatusCode::UNAVAILABLE && !fs_.ok()) return FromGrpc(fs_);
        std::this_thread::sleep_for(std::chrono::milliseconds(200 << tries));  // then resume at the committed size
    }
    return absl::UnavailableError(
        StrCat("upload of '", file.string(), "' kept failing; run the upload again to resume"));
}

StatusOr<v1::Capture> ServiceClient::UploadCapture(const fs::path& dir,
                                                   const std::function<void(const UploadProgress&)>& progress) {
    if (!fs::exists(dir / "capture.json")) return absl::NotFoundError(StrCat("'", dir.string(), "': no capture.json"));
    auto start = std::chrono::steady_clock::now();
    GROOMLIGHT_ASSIGN_OR_RETURN(auto files, CaptureFiles(dir));
    UploadProgress p;
    p.files_total = int(files.size());
    v1::CaptureManifest manifest;
    std::vector<ContentDigest> digests;
    for (const auto& [rel, abs] : files) {
        GROOMLIGHT_ASSIGN_OR_RETURN(ContentDigest d, DigestOfFile(abs));
        v1::FileEntry* e = manifest.add_files();
        e->set_path(rel);
        e->mutable_digest()->set_hash(d.hash);
        e->mutable_digest()->set_size_bytes(d.size);
        digests.push_back(d);
        p.bytes_total += d.size;
    }
    v1::FindMissingBlobsRequest fm;
    for (const auto& e : manifest.files()) *fm.add_digests() = e.digest();
    v1::FindMissingBlobsResponse missing;
    auto fc = Context(60);
    GROOMLIGHT_RETURN_IF_ERROR(FromGrpc(blobs_->FindMissingBlobs(fc.get(), fm, &missing)));
    std::set<std::string> need;
    for (const auto& d : missing.missing()) need.insert(d.hash());
    for (size_t i = 0; i < files.size(); ++i) {
        if (!need.count(digests[i].hash)) {
            p.bytes_skipped += digests[i].size;
            p.bytes_done += digests[i].size;
            ++p.files_done;
            continue;
        }
        int64_t base = p.bytes_done;
        GROOMLIGHT_RETURN_IF_ERROR(UploadBlob(files[i].second, digests[i], [&](int64_t sent) {
            p.bytes_done = base + sent;
            p.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            if (progress) progress(p);
        }));
        need.erase(digests[i].hash);  // one upload per distinct blob
        p.bytes_done = base + digests[i].size;
        ++p.files_done;
    }
    p.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (progress) progress(p);
    v1::CreateCaptureRequest req;
    *req.mutable_manifest() = manifest;
    v1::Capture cap;
    auto cc = Context(600);
    GROOMLIGHT_RETURN_IF_ERROR(FromGrpc(captures_->CreateCapture(cc.get(), req, &cap)));
    return cap;
}

StatusOr<v1::Job> ServiceClient::CreateJob(const v1::JobSpec& spec, const std::string& request_id, bool validate_only) {
    v1::CreateJobRequest req;
    *req.mutable_spec() = spec;
    req.set_request_id(request_id);
    req.set_validate_only(validate_only);
    v1::Job job;
    // Idempotent by request_id, so a lost reply is retried safely.
    for (int tries = 0;; ++tries) {
        auto c = Context(60);
        grpc::Status st = jobs_->CreateJob(c.get(), req, &job);
        if (st.ok()) return job;
        if (st.error_code() != grpc::StatusCode::UNAVAILABLE || request_id.empty() || tries >= 3) return FromGrpc(st);
        std::this_thread::sleep_for(std::chrono::milliseconds(300 << tries));
    }
}

StatusOr<v1::ListCapturesResponse> ServiceClient::ListCaptures(int page_size, const std::string& page_token) {
    v1::ListCapturesRequest req;
    req.set_page_size(page_size);
    req.set_page_token(page_token);
    v1::ListCapturesResponse resp;
    auto c = Context(30);
    GROOMLIGHT_RETURN_IF_ERROR(FromGrpc(captures_->ListCaptures(c.get(), req, &resp)));
    return resp;
}

Status ServiceClient::DeleteCapture(const std::string& name) {
    v1::DeleteCaptureRequest req;
    req.set_name(name);
    v1::DeleteCaptureResponse resp;
    auto c = Context(30);
    return FromGrpc(captures_->DeleteCapture(c.get(), req, &resp));
}

Status ServiceClient::DeleteJob(const std::string& name) {
    v1::JobNameRequest req;
    req.set_name(name);
    v1::DeleteJobResponse resp;
    auto c = Context(30);
    return FromGrpc(jobs_->DeleteJob(c.get(), req, &resp));
}

StatusOr<v1::CollectGarbageResponse> ServiceClient::CollectGarbage(bool dry_run) {
    v1::CollectGarbageRequest req;
    req.set_dry_run(dry_run);
    v1::CollectGarbageResponse resp;
    auto c = Context(600);
    GROOMLIGHT_RETURN_IF_ERROR(FromGrpc(blobs_->CollectGarbage(c.get(), req, &resp)));
    return resp;
}

StatusOr<v1::Job> ServiceClient::GetJob(const std::string& name) {
    v1::GetJobRequest req;
    req.set_name(name);
    v1::Job job;
    auto c = Context(30);
    GROOMLIGHT_RETURN_IF_ERROR(FromGrpc(jobs_->GetJob(c.get(), req, &job)));
    return job;
}

StatusOr<v1::ListJobsResponse> ServiceClient::ListJobs(int page_size, const std::string& page_token, v1::State state) {
    v1::ListJobsRequest req;
    req.set_page_size(page_size);
    req.set_page_token(page_token);
    req.set_state(state);
    v1::ListJobsResponse resp;
    auto c = Context(30);
    GROOMLIGHT_RETURN_IF_ERROR(FromGrpc(jobs_->ListJobs(c.get(), req, &resp)));
    return resp;
}

StatusOr<v1::Job> ServiceClient::Control(const std::string& op, const std::string& name) {
    v1::JobNameRequest req;
    req.set_name(name);
    v1::Job job;
    auto c = Context(30);
    grpc::Status st;
    if (op == "cancel") st = jobs_->CancelJob(c.get(), req, &job);
    else if (op == "pause") st = jobs_->PauseJob(c.get(), req, &job);
    else if (op == "resume") st = jobs_->ResumeJob(c.get(), req, &job);
    else if (op == "retry") st = jobs_->RetryJob(c.get(), req, &job);
    else return absl::InvalidArgumentError(StrCat("unknown job operation '", op, "'"));
    GROOMLIGHT_RETURN_IF_ERROR(FromGrpc(st));
    return job;
}

StatusOr<v1::Job> ServiceClient::Watch(const std::string& name,
                                       const std::function<void(const v1::JobEvent&)>& on_event, int* reconnects,
                                       int64_t after) {
    int failures = 0;
    while (true) {
        v1::WatchJobRequest req;
        req.set_name(name);
        req.set_after_sequence(after);
        auto c = Context();
        auto reader = jobs_->WatchJob(c.get(), req);
        v1::JobEvent e;
        while (reader->Read(&e)) {
            failures = 0;
            if (e.sequence() > 0) {
                if (e.sequence() <= after) continue;  // never twice
                after = e.sequence();
            }
            if (on_event) on_event(e);
        }
        grpc::Status st = reader->Finish();
        if (st.ok()) return GetJob(name);
        if (st.error_code() != grpc::StatusCode::UNAVAILABLE || ++failures > 60) return FromGrpc(st);
        if (reconnects) ++*reconnects;
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
}

Status ServiceClient::Logs(const std::string& name, int attempt, bool follow,
                           const std::function<void(const std::string&)>& on_data) {
    v1::StreamJobLogRequest req;
    req.set_name(name);
    req.set_attempt(attempt);
    req.set_follow(follow);
    auto c = Context();
    auto reader = jobs_->StreamJobLog(c.get(), req);
    v1::LogChunk chunk;
    while (reader->Read(&chunk)) on_data(chunk.data());
    return FromGrpc(reader->Finish());
}

namespace {

// Writes every byte or says why, naming the file: a full disk is an error, never a short file.
Status WriteChecked(int fd, const std::string& data, const fs::path& path) {
    size_t done = 0;
    while (done < data.size()) {
        ssize_t n = ::write(fd, data.data() + done, data.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) {
            const int err = errno;
            std::string why = StrCat("'", path.string(), "': write failed: ", std::strerror(err));
            if (err == ENOSPC || err == EDQUOT || err == EFBIG) return absl::ResourceExhaustedError(why);
            return absl::DataLossError(why);
        }
        done += size_t(n);
    }
    return Status();
}

// Streams a blob into `tmp`, then checks what landed on disk (not just what arrived).
Status ReceiveBlob(grpc::ClientContext& context, grpc::ClientReaderInterface<v1::ReadResponse>& reader,
                   const ContentDigest& d, const fs::path& tmp) {
    int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0)
        return absl::PermissionDeniedError(StrCat("'", tmp.string(), "': cannot create: ", std::strerror(errno)));
    Status status;
    v1::ReadResponse r;
    while (status.ok() && reader.Read(&r)) status = WriteChecked(fd, r.data(), tmp);
    if (status.ok() && ::fsync(fd) != 0)
        status = absl::ResourceExhaustedError(StrCat("'", tmp.string(), "': fsync failed: ", std::strerror(errno)));
    if (::close(fd) != 0 && status.ok())
        status = absl::ResourceExhaustedError(StrCat("'", tmp.string(), "': close failed: ", std::strerror(errno)));
    if (!status.ok()) context.TryCancel();  // unread messages would hold Finish until the deadline
    Status rpc = FromGrpc(reader.Finish());
    if (!status.ok()) return status;
    GROOMLIGHT_RETURN_IF_ERROR(rpc);
    GROOMLIGHT_ASSIGN_OR_RETURN(ContentDigest got, DigestOfFile(tmp));
    if (got != d)
        return absl::DataLossError(StrCat("'", tmp.string(), "': written sha256 ", got.hash, " size ", got.size,
                                          ", expected ", d.hash, " size ", d.size));
    return Status();
}

}  // namespace

Status ServiceClient::ReadBlob(const ContentDigest& d, const fs::path& dest) {
    v1::ReadRequest req;
    req.set_resource_name(StrCat("blobs/", d.hash, "/", d.size));
    auto c = Context(600);
    auto reader = blobs_->Read(c.get(), req);
    std::error_code ec;
    fs::create_directories(dest.parent_path(), ec);
    fs::path tmp = dest;
    tmp += ".partial";
    Status received = ReceiveBlob(*c, *reader, d, tmp);
    if (!received.ok()) {
        fs::remove(tmp, ec);
        return Annotate(received, StrCat("download of '", dest.string(), "': "));
    }
    fs::rename(tmp, dest, ec);
    if (ec) return absl::PermissionDeniedError(StrCat("'", dest.string(), "': ", ec.message()));
    return Status();
}

Status ServiceClient::Download(const v1::Job& job, const fs::path& out) {
    if (job.state() != v1::SUCCEEDED)
        return absl::FailedPreconditionError(
            StrCat(job.name(), " is ", v1::State_Name(job.state()), ", not SUCCEEDED"));
    std::set<std::string> paths;
    for (const v1::Artifact& a : job.artifacts()) {
        if (a.path().empty() || a.path()[0] == '/' || a.path().find("..") != std::string::npos)
            return absl::DataLossError(StrCat("artifact path '", a.path(), "' is not a safe relative path"));
        paths.insert(a.path());
    }
    // Files left from something else would read as part of this bundle: refuse them.
    std::error_code ec;
    std::vector<std::string> stale;
    for (auto it = fs::recursive_directory_iterator(out, ec); !ec && it != fs::recursive_directory_iterator();
         it.increment(ec))
        if (!it->is_directory() && !paths.count(fs::relative(it->path(), out).generic_string()))
            stale.push_back(fs::relative(it->path(), out).generic_string());
    if (!stale.empty())
        return absl::FailedPreconditionError(StrCat("'", out.string(), "' holds ", stale.size(),
                                                    " files that are not this job's (first: '", stale[0],
                                                    "'); download into an empty or new folder"));
    for (const v1::Artifact& a : job.artifacts())
        GROOMLIGHT_RETURN_IF_ERROR(ReadBlob({a.digest().hash(), a.digest().size_bytes()}, out / a.path()));
    return Status();
}

}  // namespace groomlight::client
