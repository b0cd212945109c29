// The daemon's durable state in SQLite (WAL, synchronous=FULL, one connection behind a mutex):
// captures, jobs (the Job message serialised, with its queue columns beside it), each job's
// numbered events, and idempotency keys. Every change is one transaction.
#pragma once

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "core/base/digest.h"
#include "core/base/status.h"
#include "groomlight/v1/captures.pb.h"
#include "groomlight/v1/jobs.pb.h"

struct sqlite3;

namespace groomlight::server {

class StateStore {
public:
    /// Opens (creating and upgrading unless `read_only`) and checks the store.
    static StatusOr<std::unique_ptr<StateStore>> Open(const std::filesystem::path& file, bool read_only = false);
    ~StateStore();

    // Captures, keyed by (owner, name).
    Status PutCapture(const v1::Capture& capture);
    StatusOr<v1::Capture> GetCapture(const std::string& owner, const std::string& name);
    /// Page of captures after `after_name` (by name).
    StatusOr<std::vector<v1::Capture>> ListCaptures(const std::string& owner, const std::string& after_name, int limit);
    Status DeleteCapture(const std::string& owner, const std::string& name);
    /// Jobs of `owner` on `capture` that are not terminal.
    StatusOr<int> ActiveJobsOnCapture(const std::string& owner, const std::string& name);

    /// Inserts a job (its name is assigned here) with its first event; when (owner, request_id)
    /// exists already, returns that job instead and sets *existed.
    StatusOr<v1::Job> CreateJob(v1::Job job, const std::string& request_id, bool* existed);
    StatusOr<v1::Job> GetJob(int64_t id);
    /// Writes the job and appends `events` (their sequences assigned here) in one transaction.
    Status UpdateJob(const v1::Job& job, std::vector<v1::JobEvent> events = {});
    StatusOr<std::vector<v1::Job>> ListJobs(const std::string& owner, int64_t after_id, int limit, v1::State state);
    /// Every job in one of `states`, in queue order (priority desc, id asc); owner "" = all.
    StatusOr<std::vector<v1::Job>> JobsInStates(const std::vector<v1::State>& states);
    StatusOr<std::vector<v1::JobEvent>> EventsAfter(int64_t job_id, int64_t after_sequence, int limit);
    StatusOr<int64_t> CountQueued(const std::string& owner);

    /// Blobs a principal may read and probe: those it uploaded and those its captures and jobs
    /// reference (docs/service.md, "Who sees which blob").
    Status GrantBlobs(const std::string& owner, const std::vector<ContentDigest>& digests);
    StatusOr<bool> HasBlobGrant(const std::string& owner, const ContentDigest& d);

    /// Removes a job's row and events (the caller checked that it is finished).
    Status DeleteJob(int64_t id);
    /// Unfinished jobs of `owner` that depend on `job_name`.
    StatusOr<int> ActiveDependents(const std::string& owner, const std::string& job_name);
    /// What garbage collection keeps: the hashes of every blob a capture or a job of anyone
    /// references, and of every capture's manifest (its materialised folder).
    struct References {
        std::set<std::string> blobs, manifests;
    };
    StatusOr<References> ReferencedBlobs();
    /// Forgets every grant of the given blob hashes (the blobs were removed).
    Status DropGrants(const std::vector<std::string>& hashes);

private:
    explicit StateStore(sqlite3* db) : db_(db) {}
    Status Exec(const char* sql);
    Status AppendEvents(int64_t job_id, std::vector<v1::JobEvent>& events);
    struct OwnedReferences {
        std::vector<std::pair<std::string, ContentDigest>> blobs;  ///< (owner, blob)
        std::set<std::string> manifests;
    };
    StatusOr<OwnedReferences> CollectReferences();
    Status GrantReferencedBlobs();
    Status InsertGrant(const std::string& owner, const ContentDigest& d);

    sqlite3* db_ = nullptr;
    std::mutex mu_;
};

/// The numeric id in "jobs/{id}"; INVALID_ARGUMENT naming `field` otherwise.
StatusOr<int64_t> ParseJobName(const std::string& name, const std::string& field);
bool IsTerminal(v1::State s);
/// The blobs a job's record references: its artifacts and latest checkpoint.
std::vector<ContentDigest> JobBlobs(const v1::Job& job);
int64_t NowUnixMs();

}  // namespace groomlight::server
