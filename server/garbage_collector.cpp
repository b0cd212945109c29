#include "server/garbage_collector.h"

#include <mutex>

#include "core/base/log.h"

namespace groomlight::server {

StatusOr<GarbageReport> GarbageCollector::Collect(bool dry_run) {
    std::unique_lock lock(mu_);
    GROOMLIGHT_ASSIGN_OR_RETURN(StateStore::References refs, store_.ReferencedBlobs());
    GarbageReport report;
    report.dry_run = dry_run;
    // Folders first: their files are hard links, and a blob's space is free only when both go.
    report.capture_folders_removed = captures_.RemoveUnreferenced(refs.manifests, dry_run);
    BlobStore::Sweep sweep = blobs_.SweepUnreferenced(refs.blobs, min_age_, dry_run);
    report.blobs_removed = sweep.removed;
    report.bytes_removed = sweep.bytes;
    report.blobs_kept = sweep.kept;
    if (!dry_run) GROOMLIGHT_RETURN_IF_ERROR(store_.DropGrants(sweep.removed_hashes));
    if (report.blobs_removed > 0 || report.capture_folders_removed > 0)
        GetLogger("server")->info("garbage collection{}: {} blobs ({} bytes) and {} capture folders {}, {} blobs kept",
                                  dry_run ? " (dry run)" : "", report.blobs_removed, report.bytes_removed,
                                  report.capture_folders_removed, dry_run ? "would go" : "removed", report.blobs_kept);
    return report;
}

}  // namespace groomlight::server
