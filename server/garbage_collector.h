// Blob garbage collection: the blobs no capture and no job of anyone references, older than a
// minimum age (so that an upload in progress, whose capture is not yet created, keeps its
// blobs), go with their grants, and so do the materialised folders of deleted captures. The
// daemon runs it periodically (--blob-gc-every-s) and on demand (Blobs.CollectGarbage).
#pragma once

#include <chrono>
#include <shared_mutex>

#include "core/base/status.h"
#include "server/blob_store.h"
#include "server/capture_library.h"
#include "server/state_store.h"

namespace groomlight::server {

struct GarbageReport {
    int64_t blobs_removed = 0, bytes_removed = 0, blobs_kept = 0, capture_folders_removed = 0;
    bool dry_run = false;
};

class GarbageCollector {
public:
    GarbageCollector(StateStore& store, BlobStore& blobs, CaptureLibrary& captures, std::chrono::seconds min_age)
        : store_(store), blobs_(blobs), captures_(captures), min_age_(min_age) {}

    /// A collection, exclusive of every ReferenceGuard.
    StatusOr<GarbageReport> Collect(bool dry_run);
    std::chrono::seconds min_age() const { return min_age_; }

    /// Held (shared) by whatever makes a stored blob referenced (creating a capture or a job),
    /// so that a collection never removes a blob between its check and its reference.
    std::shared_lock<std::shared_mutex> ReferenceGuard() { return std::shared_lock(mu_); }

private:
    StateStore& store_;
    BlobStore& blobs_;
    CaptureLibrary& captures_;
    const std::chrono::seconds min_age_;
    std::shared_mutex mu_;
};

}  // namespace groomlight::server
