// Content-addressed blob store on disk: cas/ab/<sha256> holds verified blobs; an upload grows in
// uploads/<key>.partial and is published only after its digest checks out (fsync, rename, fsync
// of the directory), so a crash never leaves a partial blob visible.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "core/base/digest.h"
#include "core/base/status.h"

namespace groomlight::server {

/// An upload's partial file is named by its key: the principal's, the client's upload id and the
/// digest, so that two principals never share one (see UploadKey).
class BlobStore {
public:
    BlobStore(std::filesystem::path root, int64_t max_blob_bytes);
    /// Creates the folders, removes stale temporaries and partial uploads untouched for longer
    /// than `partial_max_age`.
    Status Init(std::chrono::seconds partial_max_age = std::chrono::hours(24));

    bool Has(const ContentDigest& d) const;
    std::filesystem::path PathOf(const ContentDigest& d) const;

    /// Bytes of the upload `key` stored so far (0 when unknown).
    int64_t Committed(const std::string& key) const;
    /// Writes `data` at `offset` <= the committed size. Bytes below the committed size must equal
    /// those stored (INVALID_ARGUMENT otherwise) and are skipped: concurrent uploads of one file
    /// under one key then cooperate instead of failing each other. ALREADY_EXISTS when another
    /// writer of the same key has finished the blob meanwhile.
    StatusOr<int64_t> Append(const std::string& key, const ContentDigest& d, int64_t offset, const std::string& data);
    /// Verifies the upload against `d` and publishes it (read-only); a mismatch deletes it
    /// (INVALID_ARGUMENT). An empty blob needs no bytes; otherwise NOT_FOUND when no upload
    /// under `key` is in progress or was finished.
    Status Finish(const std::string& key, const ContentDigest& d);
    /// Removes partial uploads not written to for longer than `max_age`; returns how many.
    int ExpirePartials(std::chrono::seconds max_age);

    /// Stores bytes or a file (checkpoints, results) and returns the digest.
    StatusOr<ContentDigest> PutFile(const std::filesystem::path& file);
    /// Copies a blob to `dest` (atomically), checking its digest on the way (DATA_LOSS if not).
    Status CopyTo(const ContentDigest& d, const std::filesystem::path& dest) const;

    int64_t max_blob_bytes() const { return max_blob_bytes_; }

    /// Marks a stored blob as just used (its age for garbage collection starts again): a client
    /// told that a blob is present skips sending it, so it must outlive the upload that follows.
    void Touch(const ContentDigest& d);
    struct Sweep {
        int64_t removed = 0, bytes = 0, kept = 0;
        std::vector<std::string> removed_hashes;
    };
    /// Removes (unless `dry_run`) the blobs whose hash is not in `keep` and that were last
    /// written or touched more than `min_age` ago.
    Sweep SweepUnreferenced(const std::set<std::string>& keep, std::chrono::seconds min_age, bool dry_run);

private:
    std::filesystem::path PartialPath(const std::string& key) const;
    std::filesystem::path DonePath(const std::string& key) const;
    Status Publish(const std::filesystem::path& tmp, const ContentDigest& d);
    void TouchLocked(const ContentDigest& d);  ///< Touch, with mu_ held

    std::filesystem::path root_;
    int64_t max_blob_bytes_;
    mutable std::mutex mu_;
};

/// The partial-upload key of `principal`'s upload `resource_key` (from ParseBlobResource):
/// a file name that does not reveal the principal.
std::string UploadKey(const std::string& principal, const std::string& resource_key);

/// Parses "blobs/{hash}/{size}" or "uploads/{uuid}/blobs/{hash}/{size}"; `key` gets the upload id
/// + hash for uploads (empty for reads).
Status ParseBlobResource(const std::string& name, ContentDigest& d, std::string* key);

}  // namespace groomlight::server
