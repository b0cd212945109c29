// groomlightd end to end on 127.0.0.1 port 0: the real daemon binary, real gRPC, real SQLite and
// blob store, real stage-1 and stage-2 fits on the `tiny` capture.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "client/service/service_client.h"
#include "core/base/strings.h"
#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/pipeline/fit_job.h"
#include "core/synth/synthesize.h"
#include "tests/daemon_harness.h"

namespace groomlight {
namespace {

// Writes `size` bytes of a fixed pseudo-random pattern (`shift` picks which) to `file`; returns them.
std::string WritePatternFile(const fs::path& file, size_t size, int shift) {
    std::string bytes(size, '\0');
    for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = char((i * 2654435761u) >> shift);
    std::ofstream(file, std::ios::binary) << bytes;
    return bytes;
}

TEST(Service, UploadFitWatchDownloadMatchesALocalFit) {
    Daemon d(FreshState("e2e"));
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    int64_t uploaded = 0;
    auto cap = c.UploadCapture(TinyCapture(), [&](const client::UploadProgress& p) { uploaded = p.bytes_done; });
    ASSERT_TRUE(cap.ok()) << cap.status();
    EXPECT_EQ(uploaded, cap->total_bytes());
    auto j1 = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kQuickConfig), "e2e-1");
    ASSERT_TRUE(j1.ok()) << j1.status();
    auto j2 = c.CreateJob(Spec(cap->name(), v1::STAGE_2, kQuickConfig, j1->name()), "e2e-2");
    ASSERT_TRUE(j2.ok()) << j2.status();
    for (const auto* job : {&*j1, &*j2}) {
        std::vector<int64_t> seqs;
        int progress = 0;
        auto done = c.Watch(job->name(), [&](const v1::JobEvent& e) {
            if (e.sequence() > 0) seqs.push_back(e.sequence());
            progress += e.has_progress();
        });
        ASSERT_TRUE(done.ok()) << done.status();
        ASSERT_EQ(done->state(), v1::SUCCEEDED) << done->DebugString();
        EXPECT_GT(progress, 0);
        for (size_t i = 0; i < seqs.size(); ++i)
            ASSERT_EQ(seqs[i], int64_t(i + 1)) << "events numbered 1, 2, ... without gaps";
    }
    auto final_job = c.GetJob(j2->name());
    ASSERT_TRUE(final_job.ok());
    fs::path served = kOut / "e2e-assets";
    DownloadTo(c, *final_job, served);

    // The same fit here, same configuration and seeds.
    pipeline::FitConfig config;
    fs::path local = kOut / "e2e-local";
    LocalStage1(kQuickConfig, local, config);
    auto local_cap = capture::LoadCapture(TinyCapture());
    stage2::Stage2Control s2c;
    config.stage2.checkpoint = kOut / "local-stage2.ckpt";
    fs::remove(config.stage2.checkpoint);
    ASSERT_TRUE(pipeline::RunStage2Job(*local_cap, config, local, s2c).ok());
    ExpectSameBundle(served, local);

    // A second upload sends nothing: every blob is there.
    int64_t skipped = 0;
    auto again = c.UploadCapture(TinyCapture(), [&](const client::UploadProgress& p) { skipped = p.bytes_skipped; });
    ASSERT_TRUE(again.ok());
    EXPECT_EQ(again->name(), cap->name());
    EXPECT_EQ(skipped, cap->total_bytes());
}

// An upload abandoned half-way is removed while the daemon serves, not only at its next start.
TEST(Service, AnAbandonedUploadExpiresWhileServing) {
    Daemon d(FreshState("expire"), {"--partial-upload-max-age-s", "2"});
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    const std::string bytes = WritePatternFile(kOut / "abandoned.bin", 1 << 20, 9);
    ContentDigest dg = DigestOfBytes(bytes);
    const std::string resource = "uploads/gone-1/blobs/" + dg.hash + "/" + std::to_string(dg.size);
    {
        auto ctx = c.Context();
        v1::WriteResponse resp;
        auto w = c.blobs().Write(ctx.get(), &resp);
        v1::WriteRequest r;
        r.set_resource_name(resource);
        r.set_data(bytes.substr(0, 1 << 19));
        ASSERT_TRUE(w->Write(r));
        w->WritesDone();
        ASSERT_TRUE(w->Finish().ok());
    }
    auto committed = [&] {
        v1::QueryWriteStatusRequest q;
        q.set_resource_name(resource);
        v1::QueryWriteStatusResponse qs;
        auto qc = c.Context();
        return c.blobs().QueryWriteStatus(qc.get(), q, &qs).ok() ? qs.committed_size() : -1;
    };
    EXPECT_EQ(committed(), 1 << 19);
    int64_t now = committed();
    for (int i = 0; i < 100 && now != 0; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        now = committed();
    }
    EXPECT_EQ(now, 0) << "still there after 10 s";
}

TEST(Service, InterruptedUploadResumesAndBadDigestsAreRejected) {
    Daemon d(FreshState("upload"));
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    fs::path file = kOut / "upload.bin";
    const std::string bytes = WritePatternFile(file, 3 << 20, 13);
    ContentDigest dg = DigestOfBytes(bytes);
    std::string resource = "uploads/abc-1/blobs/" + dg.hash + "/" + std::to_string(dg.size);
    {  // 1.5 MiB, then the stream ends without finish_write (as a dropped connection would).
        auto ctx = c.Context();
        v1::WriteResponse resp;
        auto w = c.blobs().Write(ctx.get(), &resp);
        v1::WriteRequest r;
        r.set_resource_name(resource);
        r.set_data(bytes.substr(0, 1 << 20));
        ASSERT_TRUE(w->Write(r));
        v1::WriteRequest r2;
        r2.set_write_offset(1 << 20);
        r2.set_data(bytes.substr(1 << 20, 1 << 19));
        ASSERT_TRUE(w->Write(r2));
        w->WritesDone();
        ASSERT_TRUE(w->Finish().ok());
        EXPECT_EQ(resp.committed_size(), (1 << 20) + (1 << 19));
    }
    v1::QueryWriteStatusRequest q;
    q.set_resource_name(resource);
    v1::QueryWriteStatusResponse qs;
    auto qc = c.Context();
    ASSERT_TRUE(c.blobs().QueryWriteStatus(qc.get(), q, &qs).ok());
    EXPECT_EQ(qs.committed_size(), (1 << 20) + (1 << 19));
    EXPECT_FALSE(qs.complete());
    {  // A wrong write_offset is refused.
        auto ctx = c.Context();
        v1::WriteResponse resp;
        auto w = c.blobs().Write(ctx.get(), &resp);
        v1::WriteRequest r;
        r.set_resource_name(resource);
        r.set_write_offset(7);
        r.set_data("xyz");
        w->Write(r);
        w->WritesDone();
        EXPECT_EQ(w->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    }
    {  // Continue from the committed size and finish: the stored blob's digest matches.
        auto ctx = c.Context();
        v1::WriteResponse resp;
        auto w = c.blobs().Write(ctx.get(), &resp);
        v1::WriteRequest r;
        r.set_resource_name(resource);
        r.set_write_offset(qs.committed_size());
        r.set_data(bytes.substr(size_t(qs.committed_size())));
        r.set_finish_write(true);
        ASSERT_TRUE(w->Write(r));
        w->WritesDone();
        ASSERT_TRUE(w->Finish().ok());
        EXPECT_EQ(resp.committed_size(), dg.size);
    }
    fs::path back = kOut / "upload.back";
    ASSERT_TRUE(c.ReadBlob(dg, back).ok());
    EXPECT_EQ(DigestOfFile(back)->hash, dg.hash);

    // Bytes that do not match their name: rejected, nothing stored.
    std::string other = "not the bytes the digest names";
    ContentDigest lie = DigestOfBytes("something else entirely!!!!!!!");
    lie.size = int64_t(other.size());
    {
        auto ctx = c.Context();
        v1::WriteResponse resp;
        auto w = c.blobs().Write(ctx.get(), &resp);
        v1::WriteRequest r;
        r.set_resource_name("uploads/lie/blobs/" + lie.hash + "/" + std::to_string(lie.size));
        r.set_data(other);
        r.set_finish_write(true);
        w->Write(r);
        w->WritesDone();
        grpc::Status st = w->Finish();
        EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
        EXPECT_NE(st.error_message().find("DIGEST_MISMATCH"), std::string::npos) << st.error_message();
    }
    // The right hash with the wrong size is rejected too.
    ContentDigest right = DigestOfBytes(other);
    {
        auto ctx = c.Context();
        v1::WriteResponse resp;
        auto w = c.blobs().Write(ctx.get(), &resp);
        v1::WriteRequest r;
        r.set_resource_name("uploads/size/blobs/" + right.hash + "/" + std::to_string(right.size + 5));
        r.set_data(other);
        r.set_finish_write(true);
        w->Write(r);
        w->WritesDone();
        EXPECT_EQ(w->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    }
    v1::FindMissingBlobsRequest fm;
    auto* m1 = fm.add_digests();
    m1->set_hash(lie.hash);
    m1->set_size_bytes(lie.size);
    auto* m2 = fm.add_digests();
    m2->set_hash(dg.hash);
    m2->set_size_bytes(dg.size);
    v1::FindMissingBlobsResponse missing;
    auto fc = c.Context();
    ASSERT_TRUE(c.blobs().FindMissingBlobs(fc.get(), fm, &missing).ok());
    ASSERT_EQ(missing.missing_size(), 1);
    EXPECT_EQ(missing.missing(0).hash(), lie.hash);
}

TEST(Service, CaptureValidationNamesTheFileAndIdempotentCreateMakesOneJob) {
    Daemon d(FreshState("validate"));
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    // A copy of tiny with one image that does not decode.
    fs::path broken = kOut / "tiny-broken";
    fs::remove_all(broken);
    fs::copy(TinyCapture(), broken, fs::copy_options::recursive);
    auto cap_def = capture::LoadCapture(broken);
    ASSERT_TRUE(cap_def.ok());
    fs::path image = cap_def->Resolve(cap_def->frames[3].image);
    { std::ofstream(image, std::ios::binary | std::ios::trunc) << "not an image"; }
    auto bad = c.UploadCapture(broken);
    ASSERT_FALSE(bad.ok());
    EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument) << bad.status();
    EXPECT_NE(std::string(bad.status().message()).find(image.filename().string()), std::string::npos) << bad.status();

    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto a = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kQuickConfig), "same-key");
    auto b = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kQuickConfig), "same-key");
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->name(), b->name());
    auto list = c.ListJobs(100, "", v1::STATE_UNSPECIFIED);
    ASSERT_TRUE(list.ok());
    EXPECT_EQ(list->jobs_size(), 1);
    auto captures = c.ListCaptures(10, "");
    ASSERT_TRUE(captures.ok()) << captures.status();
    ASSERT_EQ(captures->captures_size(), 1) << "the broken one was never created";
    EXPECT_EQ(captures->captures(0).name(), cap->name());
    EXPECT_EQ(c.DeleteCapture("captures/none").code(), absl::StatusCode::kNotFound);
    // A bad configuration is refused at the edge, naming the key.
    auto badcfg = c.CreateJob(Spec(cap->name(), v1::STAGE_1, R"({"iterationz": 3})"), "");
    ASSERT_FALSE(badcfg.ok());
    EXPECT_NE(std::string(badcfg.status().message()).find("iterationz"), std::string::npos) << badcfg.status();
}

TEST(Service, CancelInEveryState) {
    Daemon d(FreshState("cancel"));
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    // One stage-1 worker: `running` holds it, so `queued` waits.
    auto running = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    ASSERT_TRUE(running.ok());
    ASSERT_TRUE(WaitFor(c, running->name(), [](const v1::Job& j) {
                    return j.state() == v1::RUNNING && j.progress().iteration() > 0;
                }).ok());
    auto queued = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    auto waiting = c.CreateJob(Spec(cap->name(), v1::STAGE_2, "", running->name()), "");
    auto paused = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    ASSERT_TRUE(queued.ok() && waiting.ok() && paused.ok());
    EXPECT_EQ(queued->state(), v1::QUEUED);
    EXPECT_EQ(waiting->state(), v1::WAITING_DEPENDENCY);
    ASSERT_EQ(c.Control("pause", paused->name())->state(), v1::PAUSED);
    for (const auto* j : {&*queued, &*waiting, &*paused}) {
        auto r = c.Control("cancel", j->name());
        ASSERT_TRUE(r.ok()) << r.status();
        EXPECT_EQ(r->state(), v1::CANCELLED) << j->name();
        EXPECT_TRUE(c.Control("cancel", j->name()).ok()) << "cancel is idempotent";
    }
    auto t0 = Clock::now();
    auto r = c.Control("cancel", running->name());
    ASSERT_TRUE(r.ok());
    auto ended = WaitFor(
        c, running->name(), [](const v1::Job& j) { return j.state() == v1::CANCELLED; }, 10);
    ASSERT_TRUE(ended.ok()) << ended.status();
    EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 2.0) << "cooperative cancel within 2 s";
    // A finished job cannot be cancelled.
    auto quick = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kQuickConfig), "");
    ASSERT_TRUE(WaitFor(c, quick->name(), [](const v1::Job& j) { return j.state() == v1::SUCCEEDED; }).ok());
    auto late = c.Control("cancel", quick->name());
    ASSERT_FALSE(late.ok());
    EXPECT_EQ(late.status().code(), absl::StatusCode::kFailedPrecondition);
}

// The blob files of the state directory's content store.
std::set<std::string> StoredBlobs(const fs::path& state) {
    std::set<std::string> hashes;
    for (const auto& e : fs::recursive_directory_iterator(state / "cas"))
        if (e.is_regular_file()) hashes.insert(e.path().filename().string());
    return hashes;
}

// A copy of the tiny capture with one file of its own (a blob no other capture has).
fs::path TinyCaptureWithNotes(const std::string& name) {
    fs::path dir = kOut / name;
    fs::remove_all(dir);
    fs::copy(TinyCapture(), dir, fs::copy_options::recursive);
    std::ofstream(dir / "notes.txt") << "session " << name << "\n";
    return dir;
}

// jobs delete takes only finished jobs; garbage collection removes what nothing references (a
// deleted capture's own blob and folder, a deleted job's bundle, superseded checkpoints) and
// keeps what a capture or a job, finished or running, uses; the minimum age keeps fresh blobs.
TEST(Service, JobsDeleteAndGarbageCollectionKeepWhatIsInUse) {
    const fs::path state = FreshState("gc");
    Daemon d(state, {"--blob-gc-min-age-s", "1", "--blob-gc-every-s", "0"});
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto quick = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kQuickConfig), "");
    ASSERT_TRUE(quick.ok());
    auto finished = WaitFor(c, quick->name(), [](const v1::Job& j) { return j.state() == v1::SUCCEEDED; });
    ASSERT_TRUE(finished.ok()) << finished.status();
    auto running = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    ASSERT_TRUE(running.ok());
    // Running, with a checkpoint recorded (every 10 iterations), which a collection must keep.
    ASSERT_TRUE(WaitFor(c, running->name(), [](const v1::Job& j) {
                    return j.state() == v1::RUNNING && j.has_latest_checkpoint();
                }).ok());
    auto refused = c.DeleteJob(running->name());
    EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition) << refused;
    EXPECT_NE(std::string(refused.message()).find("cancel it first"), std::string::npos) << refused;

    // A second capture with a blob of its own, deleted: that blob and its folder are garbage
    // once older than the minimum age.
    auto other = c.UploadCapture(TinyCaptureWithNotes("gc-notes"));
    ASSERT_TRUE(other.ok()) << other.status();
    std::string notes;
    for (const auto& f : other->manifest().files())
        if (f.path() == "notes.txt") notes = f.digest().hash();
    ASSERT_TRUE(c.DeleteCapture(other->name()).ok());
    auto young = c.CollectGarbage(false);
    ASSERT_TRUE(young.ok()) << young.status();
    EXPECT_TRUE(StoredBlobs(state).count(notes)) << "younger than --blob-gc-min-age-s";
    EXPECT_EQ(young->capture_folders_removed(), 1) << "a deleted capture's folder goes at once";
    EXPECT_FALSE(fs::exists(state / "captures" / other->manifest_digest().hash()));
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    auto dry = c.CollectGarbage(true);
    ASSERT_TRUE(dry.ok()) << dry.status();
    EXPECT_GE(dry->blobs_removed(), 1);
    EXPECT_TRUE(StoredBlobs(state).count(notes)) << "a dry run removes nothing";
    auto gc = c.CollectGarbage(false);
    ASSERT_TRUE(gc.ok()) << gc.status();
    std::set<std::string> stored = StoredBlobs(state);
    EXPECT_FALSE(stored.count(notes));
    // What is in use stayed: the capture's blobs, the finished job's bundle, the running job's checkpoint.
    for (const auto& f : cap->manifest().files()) EXPECT_TRUE(stored.count(f.digest().hash())) << f.path();
    for (const auto& a : finished->artifacts()) EXPECT_TRUE(stored.count(a.digest().hash())) << a.path();
    DownloadTo(c, *finished, kOut / "gc-quick");
    auto live = c.GetJob(running->name());
    ASSERT_TRUE(live.ok() && live->has_latest_checkpoint());
    EXPECT_TRUE(StoredBlobs(state).count(live->latest_checkpoint().digest().hash()));

    // The finished job deleted: gone from the store, its folder removed, its bundle then garbage.
    ASSERT_TRUE(c.DeleteJob(quick->name()).ok());
    EXPECT_EQ(c.GetJob(quick->name()).status().code(), absl::StatusCode::kNotFound);
    EXPECT_FALSE(fs::exists(state / "jobs" / quick->name().substr(5)));
    ASSERT_TRUE(c.CollectGarbage(false).ok());
    stored = StoredBlobs(state);
    for (const auto& a : finished->artifacts()) EXPECT_FALSE(stored.count(a.digest().hash())) << a.path();
    auto progressed = WaitFor(c, running->name(), [](const v1::Job& j) { return j.progress().iteration() > 30; });
    ASSERT_TRUE(progressed.ok()) << progressed.status();
    EXPECT_EQ(progressed->state(), v1::RUNNING) << "the running job's inputs were kept";
    ASSERT_TRUE(c.Control("cancel", running->name()).ok());
    ASSERT_TRUE(WaitFor(c, running->name(), [](const v1::Job& j) { return j.state() == v1::CANCELLED; }).ok());
    EXPECT_TRUE(c.DeleteJob(running->name()).ok());
    EXPECT_EQ(d.Client().DeleteJob("jobs/999").code(), absl::StatusCode::kNotFound);
}

TEST(Service, LimitsAnswerResourceExhausted) {
    Daemon d(FreshState("limits"),
             {"--max-queued-jobs", "1", "--max-blob-mib", "1", "--max-job-memory-mib", "1024", "--max-job-core-hours",
              "1", "--max-streams", "2"});
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    // A job estimated past the daemon's memory or core-time limit is refused, with the estimate.
    auto hungry = c.CreateJob(Spec(cap->name(), v1::STAGE_1, R"({"cache_spp": 256})"), "");
    ASSERT_FALSE(hungry.ok());
    EXPECT_EQ(hungry.status().code(), absl::StatusCode::kResourceExhausted) << hungry.status();
    for (const char* part : {"spec.config_json", "path caches", "GiB", "--max-job-memory-mib"})
        EXPECT_NE(std::string(hungry.status().message()).find(part), std::string::npos) << hungry.status();
    auto slow = c.CreateJob(Spec(cap->name(), v1::STAGE_1, R"({"iterations": 100000})"), "", true);
    ASSERT_FALSE(slow.ok());
    EXPECT_EQ(slow.status().code(), absl::StatusCode::kResourceExhausted) << slow.status();
    EXPECT_NE(std::string(slow.status().message()).find("--max-job-core-hours"), std::string::npos) << slow.status();
    auto a = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    ASSERT_TRUE(a.ok());
    ASSERT_TRUE(WaitFor(c, a->name(), [](const v1::Job& j) { return j.state() == v1::RUNNING; }).ok());
    // Streams past --max-streams are RESOURCE_EXHAUSTED, and a closed one frees its slot.
    auto open_watch = [&](std::unique_ptr<grpc::ClientContext>& ctx, v1::JobEvent& first) {
        ctx = c.Context();
        v1::WatchJobRequest req;
        req.set_name(a->name());
        auto reader = c.jobs().WatchJob(ctx.get(), req);
        bool got = reader->Read(&first);
        return std::make_pair(std::move(reader), got);
    };
    std::unique_ptr<grpc::ClientContext> ctx1, ctx2, ctx3;
    v1::JobEvent first;
    auto w1 = open_watch(ctx1, first);
    auto w2 = open_watch(ctx2, first);
    ASSERT_TRUE(w1.second && w2.second);
    auto w3 = open_watch(ctx3, first);
    EXPECT_FALSE(w3.second);
    grpc::Status refused = w3.first->Finish();
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refused.error_message();
    EXPECT_NE(refused.error_message().find("--max-streams"), std::string::npos) << refused.error_message();
    ctx1->TryCancel();
    (void)w1.first->Finish();
    bool freed = false;
    for (int i = 0; i < 50 && !freed; ++i) {  // the server notices the cancel within its 100 ms slice
        std::unique_ptr<grpc::ClientContext> ctx4;
        auto w4 = open_watch(ctx4, first);
        freed = w4.second;
        ctx4->TryCancel();
        (void)w4.first->Finish();
        if (!freed) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    EXPECT_TRUE(freed);
    ctx2->TryCancel();
    (void)w2.first->Finish();
    auto b = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    ASSERT_TRUE(b.ok()) << b.status();  // one queued job is within the limit
    auto over = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    ASSERT_FALSE(over.ok());
    EXPECT_EQ(over.status().code(), absl::StatusCode::kResourceExhausted) << over.status();
    EXPECT_NE(std::string(over.status().message()).find("principal:local"), std::string::npos) << over.status();
    // A blob over --max-blob-mib is refused before any byte is stored.
    std::string big(size_t(2) << 20, 'x');
    ContentDigest dg = DigestOfBytes(big);
    auto ctx = c.Context();
    v1::WriteResponse resp;
    auto w = c.blobs().Write(ctx.get(), &resp);
    v1::WriteRequest r;
    r.set_resource_name("uploads/big/blobs/" + dg.hash + "/" + std::to_string(dg.size));
    r.set_data(big.substr(0, 1 << 19));
    w->Write(r);
    w->WritesDone();
    EXPECT_EQ(w->Finish().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    // A page size below zero is invalid; a huge one is coerced.
    EXPECT_EQ(c.ListJobs(-1, "", v1::STATE_UNSPECIFIED).status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(c.ListJobs(100000, "", v1::STATE_UNSPECIFIED)->jobs_size(), 2);
    for (const auto* j : {&*a, &*b}) EXPECT_TRUE(c.Control("cancel", j->name()).ok());
}

TEST(Service, TokensAndOwnership) {
    fs::path state = FreshState("auth");
    fs::path tokens = kOut / "tokens.txt";
    { std::ofstream(tokens) << "# test tokens\nalice-token-0123456789 alice\nbob-token-0123456789ab bob\n"; }
    Daemon d(state, {"--tokens", tokens.string()});
    ASSERT_TRUE(d.Start()) << d.log();
    auto none = d.Client();
    EXPECT_EQ(none.ListJobs(10, "", v1::STATE_UNSPECIFIED).status().code(), absl::StatusCode::kUnauthenticated);
    auto wrong = d.Client("mallory-token-000000000");
    EXPECT_EQ(wrong.ListJobs(10, "", v1::STATE_UNSPECIFIED).status().code(), absl::StatusCode::kUnauthenticated);
    auto alice = d.Client("alice-token-0123456789");
    auto bob = d.Client("bob-token-0123456789ab");
    auto cap = alice.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto job = alice.CreateJob(Spec(cap->name(), v1::STAGE_1, kQuickConfig), "");
    ASSERT_TRUE(job.ok()) << job.status();
    EXPECT_EQ(bob.GetJob(job->name()).status().code(), absl::StatusCode::kNotFound);
    EXPECT_EQ(bob.Control("cancel", job->name()).status().code(), absl::StatusCode::kNotFound);
    EXPECT_EQ(bob.ListJobs(10, "", v1::STATE_UNSPECIFIED)->jobs_size(), 0);
    // Bob cannot fit Alice's capture by naming it either.
    EXPECT_EQ(bob.CreateJob(Spec(cap->name(), v1::STAGE_1, kQuickConfig), "").status().code(),
              absl::StatusCode::kInvalidArgument);
    EXPECT_TRUE(alice.GetJob(job->name()).ok());
    // SIGHUP reloads the tokens file: a new token works, a removed one stops working.
    { std::ofstream(tokens) << "alice-token-0123456789 alice\ndave-token-0123456789ab dave\n"; }
    ::kill(d.pid(), SIGHUP);
    auto dave = d.Client("dave-token-0123456789ab");
    bool reloaded = false;
    for (int i = 0; i < 50 && !reloaded; ++i) {
        reloaded = dave.ListJobs(10, "", v1::STATE_UNSPECIFIED).ok();
        if (!reloaded) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    EXPECT_TRUE(reloaded);
    EXPECT_EQ(bob.ListJobs(10, "", v1::STATE_UNSPECIFIED).status().code(), absl::StatusCode::kUnauthenticated);
    EXPECT_TRUE(alice.GetJob(job->name()).ok());
    // A broken file on SIGHUP keeps the tokens in force.
    { std::ofstream(tokens) << "alice-token-0123456789 alice\nalice-token-0123456789 eve\n"; }
    ::kill(d.pid(), SIGHUP);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_TRUE(dave.ListJobs(10, "", v1::STATE_UNSPECIFIED).ok());
    // A token given twice is an error naming its line, not a silent choice of principal.
    fs::path twice = kOut / "tokens-twice.txt";
    { std::ofstream(twice) << "alice-token-0123456789 alice\nalice-token-0123456789 mallory\n"; }
    Daemon dup(FreshState("auth-dup"), {"--tokens", twice.string()});
    EXPECT_FALSE(dup.Start());
    EXPECT_EQ(dup.exit_code(), 2);
    EXPECT_NE(dup.log().find("line 2: this token appears on an earlier line"), std::string::npos) << dup.log();
    // Not on loopback without tokens: refuses to start.
    Daemon open(FreshState("auth-open"), {}, "0.0.0.0:0");
    EXPECT_FALSE(open.Start());
    EXPECT_EQ(open.exit_code(), 2);
    EXPECT_NE(open.log().find("not loopback"), std::string::npos) << open.log();
    // A misspelt key of the config file stops the start, naming the line and the key.
    fs::path ini = kOut / "daemon-typo.ini";
    { std::ofstream(ini) << "# groomlightd\nlog-level = warn\nmax_queued_jobs = 3\n"; }
    Daemon typo(FreshState("auth-typo"), {"--config", ini.string()});
    EXPECT_FALSE(typo.Start());
    EXPECT_EQ(typo.exit_code(), 2);
    EXPECT_NE(typo.log().find("line 3: unknown key 'max_queued_jobs' (did you mean 'max-queued-jobs'?)"),
              std::string::npos)
        << typo.log();
}

// The daemon's children (its fit processes), from /proc.
std::vector<pid_t> ChildrenOf(pid_t pid) {
    std::vector<pid_t> out;
    for (const auto& task : fs::directory_iterator(StrCat("/proc/", pid, "/task"))) {
        std::istringstream in(ReadText(task.path() / "children"));
        for (pid_t child; in >> child;) out.push_back(child);
    }
    return out;
}

// A fit process killed with SIGKILL fails its attempt only: the daemon keeps serving, the log
// names the signal, and the next attempt resumes from the checkpoint and succeeds.
TEST(Service, AFitProcessThatDiesFailsOnlyItsAttempt) {
    Daemon d(FreshState("fit-process-kill"));
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    const char* config =
        R"({"iterations": 60, "validate_every": 0, "patience": 0, "cache_spp": 4, "refresh_every": 50})";
    auto job = c.CreateJob(Spec(cap->name(), v1::STAGE_1, config), "");
    ASSERT_TRUE(job.ok()) << job.status();
    auto mid = WaitFor(
        c, job->name(), [](const v1::Job& j) { return j.latest_checkpoint().iteration() >= 10; }, 120);
    ASSERT_TRUE(mid.ok()) << mid.status();
    std::vector<pid_t> children = ChildrenOf(d.pid());
    ASSERT_EQ(children.size(), 1u) << "one fit process per running job";
    ASSERT_EQ(::kill(children[0], SIGKILL), 0);
    auto done = WaitFor(
        c, job->name(), [](const v1::Job& j) { return IsTerminalState(j.state()); }, 180);
    ASSERT_TRUE(done.ok()) << done.status();
    EXPECT_EQ(done->state(), v1::SUCCEEDED) << done->DebugString();
    EXPECT_EQ(done->attempt(), 2);
    EXPECT_GE(done->resumed_from_iteration(), mid->latest_checkpoint().iteration());
    EXPECT_EQ(::kill(d.pid(), 0), 0) << "the daemon itself is alive";
    std::string first_log;
    ASSERT_TRUE(c.Logs(job->name(), 1, false, [&](const std::string& s) { first_log += s; }).ok());
    EXPECT_NE(first_log.find("killed by signal 9"), std::string::npos) << first_log;
}

// A fit past the daemon's memory limit fails its job with a message, and the daemon serves on.
TEST(Service, AFitPastTheMemoryLimitFailsItsJobNotTheDaemon) {
    // The admission estimate would refuse this job; switched off, the process limit must hold.
    Daemon d(FreshState("fit-memory"),
             {"--fit-memory-mib", "1500", "--max-job-memory-mib", "1000000", "--max-job-core-hours", "0"});
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    // 4096 samples per pixel of every cached path: gigabytes on any capture.
    v1::JobSpec spec = Spec(cap->name(), v1::STAGE_1, R"({"iterations": 5, "cache_spp": 4096, "batch": 64})");
    spec.set_max_attempts(1);
    auto job = c.CreateJob(spec, "");
    ASSERT_TRUE(job.ok()) << job.status();
    auto done = WaitFor(
        c, job->name(), [](const v1::Job& j) { return IsTerminalState(j.state()); }, 120);
    ASSERT_TRUE(done.ok()) << done.status();
    EXPECT_EQ(done->state(), v1::FAILED);
    EXPECT_TRUE(done->error().message().find("memory") != std::string::npos ||
                done->error().message().find("signal") != std::string::npos)
        << done->error().message();
    std::cerr << "over the limit: " << done->error().message() << "\n";
    EXPECT_EQ(::kill(d.pid(), 0), 0);
    EXPECT_TRUE(c.GetJob(job->name()).ok()) << "still serving";
}

// A size-limited tmpfs mounted for one test (needs root; the test skips without it).
class SmallDisk {
public:
    SmallDisk(fs::path dir, int mib) : dir_(std::move(dir)) {
        (void)std::system(("umount -l '" + dir_.string() + "' 2>/dev/null").c_str());  // a killed run's
        fs::create_directories(dir_);
        std::string cmd = StrCat("mount -t tmpfs -o size=", mib, "m tmpfs '", dir_.string(), "' 2>/dev/null");
        mounted_ = ::geteuid() == 0 && std::system(cmd.c_str()) == 0;
    }
    ~SmallDisk() {
        if (mounted_) (void)std::system(("umount -l '" + dir_.string() + "'").c_str());
    }
    bool mounted() const { return mounted_; }
    // Writes zeros until the disk is full; returns the filler's path.
    fs::path Fill() const {
        fs::path filler = dir_ / "filler";
        int fd = ::open(filler.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        std::string zeros(1 << 16, '\0');
        while (::write(fd, zeros.data(), zeros.size()) > 0) {}
        ::close(fd);
        return filler;
    }

private:
    fs::path dir_;
    bool mounted_ = false;
};

// A full state disk or download target: clean errors, nothing reported done that is not, a
// read-only start that says why, and normal service once space returns.
TEST(Service, AFullDiskIsAnErrorNeverLostData) {
    SmallDisk state_disk(kOut / "full-state-disk", 40);
    if (!state_disk.mounted()) GTEST_SKIP() << "needs root to mount a small tmpfs";
    const fs::path state = kOut / "full-state-disk" / "state";
    const std::vector<std::string> flags = {"--min-free-mib", "4"};
    auto d = std::make_unique<Daemon>(state, flags);
    ASSERT_TRUE(d->Start()) << d->log();
    auto c = d->Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    fs::path file = kOut / "full.bin";
    ContentDigest dg = DigestOfBytes(WritePatternFile(file, 6 << 20, 9));
    fs::path filler = state_disk.Fill();
    Status full = c.UploadBlob(file, dg, nullptr);
    EXPECT_EQ(full.code(), absl::StatusCode::kResourceExhausted) << full;
    EXPECT_EQ(c.ReadBlob(dg, kOut / "full.back").code(), absl::StatusCode::kNotFound) << "nothing half stored";
    // Restarted on the full disk: read-only, and it says so; what was stored still reads back.
    d->Terminate(30);
    d = std::make_unique<Daemon>(state, flags);
    ASSERT_TRUE(d->Start()) << d->log();
    EXPECT_NE(d->log().find("serving read-only"), std::string::npos) << d->log();
    auto ro = d->Client();
    {
        v1::GetCaptureRequest req;
        req.set_name(cap->name());
        v1::Capture got;
        auto ctx = ro.Context();
        EXPECT_TRUE(ro.captures().GetCapture(ctx.get(), req, &got).ok());
    }
    EXPECT_TRUE(ro.ReadBlob(DigestOfBytes(ReadText(TinyCapture() / "capture.json")), kOut / "ro.json").ok());
    auto refused = ro.CreateJob(Spec(cap->name(), v1::STAGE_1, kQuickConfig), "");
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kUnavailable) << refused.status();
    EXPECT_NE(refused.status().message().find("read-only"), std::string::npos);
    // Space returns: a restart serves writes again and the upload completes.
    fs::remove(filler);
    d->Terminate(30);
    d = std::make_unique<Daemon>(state, flags);
    ASSERT_TRUE(d->Start()) << d->log();
    auto again = d->Client();
    EXPECT_TRUE(again.UploadBlob(file, dg, nullptr).ok());
    // A download target that fills up: an error naming the file, and no file left behind.
    SmallDisk target(kOut / "full-download", 2);
    ASSERT_TRUE(target.mounted());
    fs::path dest = kOut / "full-download" / "full.bin";
    Status short_write = again.ReadBlob(dg, dest);
    EXPECT_EQ(short_write.code(), absl::StatusCode::kResourceExhausted) << short_write;
    EXPECT_NE(short_write.message().find("full.bin"), std::string::npos) << short_write;
    EXPECT_FALSE(fs::exists(dest));
    EXPECT_FALSE(fs::exists(dest.string() + ".partial"));
}

// The state disk fills up while a job runs: the job's transition cannot be stored, so the daemon
// stops (exit 1) rather than leave the job RUNNING with no worker; once space returns, a restart
// recovers the job and it succeeds.
TEST(Service, AStateDiskThatFillsDuringAFitStopsTheDaemonForRecovery) {
    SmallDisk disk(kOut / "filling-disk", 64);
    if (!disk.mounted()) GTEST_SKIP() << "needs root to mount a small tmpfs";
    const fs::path state = kOut / "filling-disk" / "state";
    const std::vector<std::string> flags = {"--min-free-mib", "1"};
    auto d = std::make_unique<Daemon>(state, flags);
    ASSERT_TRUE(d->Start()) << d->log();
    auto c = d->Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto job = c.CreateJob(
        Spec(cap->name(), v1::STAGE_1,
             R"({"iterations": 60, "validate_every": 0, "patience": 0, "cache_spp": 4, "refresh_every": 50})"),
        "");
    ASSERT_TRUE(job.ok()) << job.status();
    auto mid = WaitFor(
        c, job->name(), [](const v1::Job& j) { return j.latest_checkpoint().iteration() >= 10; }, 120);
    ASSERT_TRUE(mid.ok()) << mid.status();
    fs::path filler = disk.Fill();
    const double stopped_s = d->WaitForExit(120);
    EXPECT_GE(stopped_s, 0) << "the daemon kept running with a job it cannot record";
    EXPECT_EQ(d->exit_code(), 1);
    fs::remove(filler);
    d = std::make_unique<Daemon>(state, flags);
    ASSERT_TRUE(d->Start()) << d->log();
    auto c2 = d->Client();
    auto done = WaitFor(
        c2, job->name(), [](const v1::Job& j) { return IsTerminalState(j.state()); }, 180);
    ASSERT_TRUE(done.ok()) << done.status();
    EXPECT_EQ(done->state(), v1::SUCCEEDED) << done->DebugString();
    std::cerr << "disk filled at checkpoint " << mid->latest_checkpoint().iteration() << "; the daemon stopped after "
              << stopped_s << " s; the job then resumed from iteration " << done->resumed_from_iteration() << "\n";
}

// Load, then a fault: 16 clients upload one capture at once (sharing every file) while jobs run
// and 8 watchers follow them; then kill -9 during concurrent uploads and fits, a restart on the
// same port, and every upload, job and digest completes.
TEST(Service, SixteenClientsThenKill9DuringUploadsAndFits) {
    const fs::path state = FreshState("load");
    const std::vector<std::string> flags = {"--stage1-workers", "2", "--threads-per-job", "1"};
    auto d = std::make_unique<Daemon>(state, flags);
    ASSERT_TRUE(d->Start()) << d->log();
    const std::string address = d->address();
    auto t0 = Clock::now();
    std::vector<StatusOr<v1::Capture>> caps(16, absl::UnknownError("not run"));
    std::vector<std::thread> threads;
    for (size_t i = 0; i < caps.size(); ++i)
        threads.emplace_back([&, i] { caps[i] = d->Client().UploadCapture(TinyCapture()); });
    for (auto& t : threads) t.join();
    threads.clear();
    for (const auto& cap : caps) ASSERT_TRUE(cap.ok()) << cap.status();
    const double upload_s = std::chrono::duration<double>(Clock::now() - t0).count();
    const char* config =
        R"({"iterations": 20, "validate_every": 0, "patience": 0, "cache_spp": 4, "refresh_every": 50})";
    std::vector<std::string> jobs;
    auto c = d->Client();
    for (int i = 0; i < 4; ++i) {
        auto job = c.CreateJob(Spec(caps[0]->name(), v1::STAGE_1, config), StrCat("load-", i));
        ASSERT_TRUE(job.ok()) << job.status();
        jobs.push_back(job->name());
    }
    std::vector<StatusOr<v1::Job>> watched(8, absl::UnknownError("not run"));
    for (size_t w = 0; w < watched.size(); ++w)
        threads.emplace_back(
            [&, w] { watched[w] = d->Client().Watch(jobs[w % jobs.size()], [](const v1::JobEvent&) {}); });
    // While they run: kill -9 in the middle of a second round of concurrent uploads.
    auto mid = WaitFor(
        c, jobs[0], [](const v1::Job& j) { return j.latest_checkpoint().iteration() >= 10; }, 120);
    ASSERT_TRUE(mid.ok()) << mid.status();
    fs::path big = kOut / "load.bin";
    ContentDigest dg = DigestOfBytes(WritePatternFile(big, 8 << 20, 7));
    std::vector<std::thread> uploads;
    for (int u = 0; u < 4; ++u) uploads.emplace_back([&] { (void)d->Client().UploadBlob(big, dg, nullptr); });
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    d->Kill(SIGKILL);
    for (auto& t : uploads) t.join();
    for (auto& t : threads) t.join();  // the watchers end when their server goes
    d = std::make_unique<Daemon>(state, flags, address);
    ASSERT_TRUE(d->Start()) << d->log();
    auto c2 = d->Client();
    ASSERT_TRUE(c2.UploadBlob(big, dg, nullptr).ok()) << "the upload resumes";
    ASSERT_TRUE(c2.ReadBlob(dg, kOut / "load.back").ok());
    EXPECT_EQ(DigestOfFile(kOut / "load.back")->hash, dg.hash);
    for (const std::string& name : jobs) {
        auto done = WaitFor(
            c2, name, [](const v1::Job& j) { return IsTerminalState(j.state()); }, 240);
        ASSERT_TRUE(done.ok()) << done.status();
        EXPECT_EQ(done->state(), v1::SUCCEEDED) << done->DebugString();
        DownloadTo(c2, *done, kOut / ("load-" + name.substr(5)));  // every artifact's digest checked
    }
    EXPECT_EQ(c2.ListJobs(100, "", v1::STATE_UNSPECIFIED)->jobs_size(), 4) << "no job lost or doubled";
    std::cerr << "16 concurrent uploads of tiny in " << upload_s << " s; 4 jobs resumed after kill -9\n";
}

// Blobs by digest are per principal: Bob neither reads, probes nor disturbs Alice's, and must send
// the bytes of a file Alice stored before he may use it.
TEST(Service, BlobsAreScopedToThePrincipalsThatUploadedThem) {
    fs::path tokens = kOut / "tokens-blobs.txt";
    { std::ofstream(tokens) << "alice-token-0123456789 alice\nbob-token-0123456789ab bob\n"; }
    Daemon d(FreshState("blob-scope"), {"--tokens", tokens.string()});
    ASSERT_TRUE(d.Start()) << d.log();
    auto alice = d.Client("alice-token-0123456789");
    auto bob = d.Client("bob-token-0123456789ab");
    std::string bytes(1 << 20, 'a');
    fs::path file = kOut / "scoped.bin";
    { std::ofstream(file, std::ios::binary) << bytes; }
    ContentDigest dg = DigestOfBytes(bytes);
    ASSERT_TRUE(alice.UploadBlob(file, dg, nullptr).ok());
    EXPECT_TRUE(alice.ReadBlob(dg, kOut / "scoped.alice").ok());
    EXPECT_EQ(bob.ReadBlob(dg, kOut / "scoped.bob").code(), absl::StatusCode::kNotFound);
    v1::FindMissingBlobsRequest fm;
    fm.add_digests()->set_hash(dg.hash);
    fm.mutable_digests(0)->set_size_bytes(dg.size);
    v1::FindMissingBlobsResponse missing;
    auto fc = bob.Context();
    ASSERT_TRUE(bob.blobs().FindMissingBlobs(fc.get(), fm, &missing).ok());
    EXPECT_EQ(missing.missing_size(), 1) << "Bob can probe Alice's blob";
    {  // Bob cannot claim it by finishing an upload with no bytes...
        auto ctx = bob.Context();
        v1::WriteResponse resp;
        auto w = bob.blobs().Write(ctx.get(), &resp);
        v1::WriteRequest r;
        r.set_resource_name("uploads/r1/blobs/" + dg.hash + "/" + std::to_string(dg.size));
        r.set_finish_write(true);
        w->Write(r);
        w->WritesDone();
        EXPECT_EQ(w->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
    }
    EXPECT_EQ(bob.ReadBlob(dg, kOut / "scoped.bob").code(), absl::StatusCode::kNotFound);
    // ...but sending them grants him the stored copy.
    ASSERT_TRUE(bob.UploadBlob(file, dg, nullptr).ok());
    EXPECT_TRUE(bob.ReadBlob(dg, kOut / "scoped.bob").ok());
    // Junk Bob writes under the resource name of Alice's upload lands in his own partial upload.
    std::string other(1 << 20, 'b');
    ContentDigest og = DigestOfBytes(other);
    const std::string resource = "uploads/shared/blobs/" + og.hash + "/" + std::to_string(og.size);
    auto write = [&](client::ServiceClient& c, const std::string& data, int64_t offset, bool finish) {
        auto ctx = c.Context();
        v1::WriteResponse resp;
        auto w = c.blobs().Write(ctx.get(), &resp);
        v1::WriteRequest r;
        r.set_resource_name(resource);
        r.set_write_offset(offset);
        r.set_data(data);
        r.set_finish_write(finish);
        w->Write(r);
        w->WritesDone();
        return w->Finish();
    };
    ASSERT_TRUE(write(alice, other.substr(0, 1000), 0, false).ok());
    ASSERT_TRUE(write(bob, std::string(5000, 'x'), 0, false).ok());
    grpc::Status done = write(alice, other.substr(1000), 1000, true);
    EXPECT_TRUE(done.ok()) << done.error_message();
}

// Eight clients of one principal upload the same file at once (one stable upload id): all succeed.
// An empty file uploads too.
TEST(Service, ConcurrentUploadsOfOneFileAllSucceed) {
    Daemon d(FreshState("upload-concurrent"));
    ASSERT_TRUE(d.Start()) << d.log();
    fs::path file = kOut / "concurrent.bin";
    ContentDigest dg = DigestOfBytes(WritePatternFile(file, 6 << 20, 11));
    std::vector<Status> results(8);
    std::vector<std::thread> threads;
    for (size_t t = 0; t < results.size(); ++t)
        threads.emplace_back([&, t] { results[t] = d.Client().UploadBlob(file, dg, nullptr); });
    for (auto& t : threads) t.join();
    for (size_t t = 0; t < results.size(); ++t) EXPECT_TRUE(results[t].ok()) << t << ": " << results[t];
    auto c = d.Client();
    ASSERT_TRUE(c.ReadBlob(dg, kOut / "concurrent.back").ok());
    EXPECT_EQ(DigestOfFile(kOut / "concurrent.back")->hash, dg.hash);
    fs::path empty = kOut / "empty.bin";
    { std::ofstream{empty}; }
    ContentDigest eg = DigestOfBytes("");
    Status e = c.UploadBlob(empty, eg, nullptr);
    EXPECT_TRUE(e.ok()) << e;
    EXPECT_TRUE(c.ReadBlob(eg, kOut / "empty.back").ok());
}

// Manifest paths the store reserves or cannot hold are refused naming the entry; a file named
// like the server's completion marker no longer reaches the store.
TEST(Service, ManifestPathsAreCanonicalAndNeverReserved) {
    Daemon d(FreshState("manifest-paths"));
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    fs::path file = kOut / "marker.txt";
    { std::ofstream(file) << "victim bytes\n"; }
    ContentDigest dg = DigestOfBytes("victim bytes\n");
    ASSERT_TRUE(c.UploadBlob(file, dg, nullptr).ok());
    const std::pair<std::vector<std::string>, std::string> cases[] = {
        {{".complete", "capture.json"}, "names starting with '.' are reserved"},
        {{"capture.json", "images/.hidden"}, "names starting with '.' are reserved"},
        {{"a//b", "capture.json"}, "empty components"},
        {{"a", "a/b", "capture.json"}, "lies under 'a', which is a file"},
        {{"capture.json", "x/../y"}, "'.' or '..'"},
        {{"/etc/passwd", "capture.json"}, "must be relative"},
    };
    for (const auto& [paths, expected] : cases) {
        v1::CreateCaptureRequest req;
        for (const std::string& p : paths) {
            v1::FileEntry* f = req.mutable_manifest()->add_files();
            f->set_path(p);
            f->mutable_digest()->set_hash(dg.hash);
            f->mutable_digest()->set_size_bytes(dg.size);
        }
        v1::Capture out;
        auto ctx = c.Context();
        grpc::Status st = c.captures().CreateCapture(ctx.get(), req, &out);
        EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << paths[0];
        EXPECT_NE(st.error_message().find(expected), std::string::npos) << st.error_message();
    }
    fs::path back = kOut / "marker.back";
    ASSERT_TRUE(c.ReadBlob(dg, back).ok());
    EXPECT_EQ(ReadText(back), "victim bytes\n");
}

// A self-signed certificate for 127.0.0.1 (openssl is one of deploy/install_deps.sh's packages).
void MakeCertificate(const fs::path& dir, const std::string& name) {
    std::string cmd =
        "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=127.0.0.1 -addext subjectAltName=IP:127.0.0.1 "
        "-keyout " +
        (dir / (name + ".key")).string() + " -out " + (dir / (name + ".crt")).string() + " 2>/dev/null";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
}

TEST(Service, TlsWithTokens) {
    fs::path state = FreshState("tls");
    fs::create_directories(kOut / "tls-certs");
    MakeCertificate(kOut / "tls-certs", "server");
    MakeCertificate(kOut / "tls-certs", "other");
    fs::path tokens = kOut / "tls-tokens.txt";
    { std::ofstream(tokens) << "carol-token-0123456789 carol\n"; }
    Daemon d(state,
             {"--tokens", tokens.string(), "--tls-cert", (kOut / "tls-certs/server.crt").string(), "--tls-key",
              (kOut / "tls-certs/server.key").string()});
    ASSERT_TRUE(d.Start()) << d.log();
    auto connect = [&](const std::string& ca, const std::string& token) {
        client::ConnectOptions o;
        o.server = d.address();
        o.tls_ca = ca;
        o.token = token;
        return client::ServiceClient(o);
    };
    auto good = connect((kOut / "tls-certs/server.crt").string(), "carol-token-0123456789");
    auto listed = good.ListJobs(10, "", v1::STATE_UNSPECIFIED);
    EXPECT_TRUE(listed.ok()) << listed.status();
    auto no_token = connect((kOut / "tls-certs/server.crt").string(), "");
    EXPECT_EQ(no_token.ListJobs(10, "", v1::STATE_UNSPECIFIED).status().code(), absl::StatusCode::kUnauthenticated);
    // A client that trusts another CA, or speaks plaintext, never gets through.
    auto wrong_ca = connect((kOut / "tls-certs/other.crt").string(), "carol-token-0123456789");
    auto r1 = wrong_ca.ListJobs(10, "", v1::STATE_UNSPECIFIED);
    EXPECT_EQ(r1.status().code(), absl::StatusCode::kUnavailable) << r1.status();
    auto plain = connect("", "carol-token-0123456789");
    auto r2 = plain.ListJobs(10, "", v1::STATE_UNSPECIFIED);
    EXPECT_EQ(r2.status().code(), absl::StatusCode::kUnavailable) << r2.status();
    // Each is one sentence with the next step, not gRPC's internals.
    EXPECT_NE(std::string(r1.status().message()).find("TLS handshake"), std::string::npos) << r1.status();
    EXPECT_NE(std::string(r1.status().message()).find("other.crt"), std::string::npos) << r1.status();
    EXPECT_NE(std::string(r2.status().message()).find("--tls-ca"), std::string::npos) << r2.status();
    std::string no_token_message(no_token.ListJobs(10, "", v1::STATE_UNSPECIFIED).status().message());
    EXPECT_NE(no_token_message.find("GROOMLIGHT_TOKEN"), std::string::npos) << no_token_message;
    d.Kill(SIGTERM);
    auto gone = good.ListJobs(10, "", v1::STATE_UNSPECIFIED);
    EXPECT_NE(std::string(gone.status().message()).find("no groomlightd answers at " + d.address()), std::string::npos)
        << gone.status();
}

TEST(Service, Kill9DuringStage1ResumesFromItsCheckpoint) {
    fs::path state = FreshState("kill9");
    auto d = std::make_unique<Daemon>(state);
    ASSERT_TRUE(d->Start()) << d->log();
    auto c = d->Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto job = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "kill9");
    ASSERT_TRUE(job.ok());
    auto mid = WaitFor(
        c, job->name(), [](const v1::Job& j) { return j.latest_checkpoint().iteration() >= 30; }, 120);
    ASSERT_TRUE(mid.ok()) << mid.status();
    d->Kill(SIGKILL);
    int checkpoint = mid->latest_checkpoint().iteration();
    // A second daemon on the same state directory refuses while one holds it.
    d = std::make_unique<Daemon>(state);
    ASSERT_TRUE(d->Start()) << d->log();
    Daemon second(state);
    EXPECT_FALSE(second.Start());
    EXPECT_NE(second.exit_code(), 0);
    auto c2 = d->Client();
    auto done = WaitFor(
        c2, job->name(), [](const v1::Job& j) { return j.state() == v1::SUCCEEDED || j.state() == v1::FAILED; }, 180);
    ASSERT_TRUE(done.ok()) << done.status();
    ASSERT_EQ(done->state(), v1::SUCCEEDED) << done->DebugString();
    EXPECT_EQ(done->attempt(), 2);
    EXPECT_GE(done->resumed_from_iteration(), checkpoint) << "resumed from its checkpoint, not from zero";
    std::cerr << "kill -9 at checkpoint " << checkpoint << "; attempt 2 resumed from iteration "
              << done->resumed_from_iteration() << "\n";
    auto list = c2.ListJobs(100, "", v1::STATE_UNSPECIFIED);
    EXPECT_EQ(list->jobs_size(), 1);
    // The resumed fit ends where an uninterrupted one does.
    ExpectTheBundleOfAnUninterruptedFit(c2, *done, kLongConfig, "kill9");
}

TEST(Service, WatchReconnectsWithoutMissingEventsAndStreamsLeaveNothingBehind) {
    Daemon d(FreshState("watch"), {"--heartbeat-s", "0.3"});
    ASSERT_TRUE(d.Start()) << d.log();
    auto c = d.Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok());
    auto count = [&](const char* what) {
        if (std::string(what) == "fd") {
            int n = 0;
            for (auto& e : fs::directory_iterator("/proc/" + std::to_string(d.pid()) + "/fd")) {
                (void)e;
                ++n;
            }
            return n;
        }
        std::ifstream in("/proc/" + std::to_string(d.pid()) + "/status");
        std::string line;
        while (std::getline(in, line))
            if (line.rfind("Threads:", 0) == 0) return std::stoi(line.substr(8));
        return -1;
    };
    auto job = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    ASSERT_TRUE(job.ok());
    // Watch in pieces: read a few events, drop the stream, reconnect after the last sequence.
    std::vector<int64_t> seen;
    int heartbeats = 0;
    while (true) {
        auto ctx = c.Context();
        v1::WatchJobRequest req;
        req.set_name(job->name());
        req.set_after_sequence(seen.empty() ? 0 : seen.back());
        auto reader = c.jobs().WatchJob(ctx.get(), req);
        v1::JobEvent e;
        int taken = 0;
        bool terminal = false;
        while (taken < 5 && reader->Read(&e)) {
            if (e.has_heartbeat()) {
                ++heartbeats;
                continue;
            }
            if (e.sequence() == 0) continue;  // the snapshot
            seen.push_back(e.sequence());
            ++taken;
            if (e.has_state_change() && IsTerminalState(e.state_change().to())) terminal = true;
        }
        ctx->TryCancel();
        (void)reader->Finish();
        if (terminal) break;
        if (seen.size() > 5000) FAIL() << "runaway watch";
    }
    for (size_t i = 0; i < seen.size(); ++i)
        ASSERT_EQ(seen[i], int64_t(i + 1)) << "pieces join without gaps or repeats";
    std::vector<int64_t> all;
    ASSERT_TRUE(c.Watch(job->name(), [&](const v1::JobEvent& e) {
                     if (e.sequence() > 0) all.push_back(e.sequence());
                 }).ok());
    EXPECT_EQ(all, seen);

    // A quiet stream gets heartbeats: watch a paused job for a second.
    auto quiet = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    ASSERT_TRUE(c.Control("pause", quiet->name()).ok());
    {
        auto ctx = c.Context(1.2);
        v1::WatchJobRequest req;
        req.set_name(quiet->name());
        auto reader = c.jobs().WatchJob(ctx.get(), req);
        v1::JobEvent e;
        int hb = 0;
        while (reader->Read(&e)) hb += e.has_heartbeat();
        (void)reader->Finish();
        EXPECT_GE(hb, 2);
    }

    // 100 connect/disconnect cycles: no thread or descriptor stays behind.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    int fd0 = count("fd"), th0 = count("threads");
    for (int i = 0; i < 100; ++i) {
        auto ctx = c.Context();
        v1::WatchJobRequest req;
        req.set_name(quiet->name());
        auto reader = c.jobs().WatchJob(ctx.get(), req);
        v1::JobEvent e;
        reader->Read(&e);
        ctx->TryCancel();
        (void)reader->Finish();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(800));
    int fd1 = count("fd"), th1 = count("threads");
    std::cerr << "after 100 watch cycles: fds " << fd0 << " -> " << fd1 << ", threads " << th0 << " -> " << th1 << "\n";
    EXPECT_LE(fd1, fd0 + 2);
    EXPECT_LE(th1, th0 + 2);
}

TEST(Service, SigtermDrainsWithinItsBoundAndTheJobResumes) {
    fs::path state = FreshState("sigterm");
    auto d = std::make_unique<Daemon>(state);
    ASSERT_TRUE(d->Start()) << d->log();
    auto c = d->Client();
    auto cap = c.UploadCapture(TinyCapture());
    ASSERT_TRUE(cap.ok());
    auto job = c.CreateJob(Spec(cap->name(), v1::STAGE_1, kLongConfig), "");
    ASSERT_TRUE(job.ok());
    ASSERT_TRUE(WaitFor(
                    c, job->name(), [](const v1::Job& j) { return j.progress().iteration() >= 15; }, 60)
                    .ok());
    // A watcher is open during the drain; it must end, not hang.
    std::thread watcher([&] {
        auto w = d->Client();
        auto ctx = w.Context(20);
        v1::WatchJobRequest req;
        req.set_name(job->name());
        auto reader = w.jobs().WatchJob(ctx.get(), req);
        v1::JobEvent e;
        while (reader->Read(&e)) {}
        (void)reader->Finish();
    });
    double took = d->Terminate(10);
    watcher.join();
    ASSERT_GE(took, 0) << "groomlightd did not exit within 10 s of SIGTERM";
    EXPECT_EQ(d->exit_code(), 0);
    std::cerr << "SIGTERM during a fit: exited in " << took << " s\n";
    d = std::make_unique<Daemon>(state);
    ASSERT_TRUE(d->Start()) << d->log();
    auto c2 = d->Client();
    auto done = WaitFor(
        c2, job->name(), [](const v1::Job& j) { return IsTerminalState(j.state()); }, 180);
    ASSERT_TRUE(done.ok()) << done.status();
    EXPECT_EQ(done->state(), v1::SUCCEEDED) << done->DebugString();
    EXPECT_GE(done->resumed_from_iteration(), 15);
}

}  // namespace
}  // namespace groomlight
