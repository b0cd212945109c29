// Content-addressed blob store on disk: cas/ab/<sha256> holds verified blobs; an upload grows in
// uploads/<key>.partial and is published only after its digest checks out (fsync, rename, fsync
// of the directory), so a crash never leaves a partial blob visible.
#pragma once

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>

#include "core/base/digest.h"
#include "core/base/status.h"

namespace groomlight::server {

class BlobStore {
public:
    BlobStore(std::filesystem::path root, int64_t max_blob_bytes);
    Status Init();  ///< creates the folders, removes stale temporaries

    bool Has(const ContentDigest& d) const;
    std::filesystem::path PathOf(const ContentDigest& d) const;

    /// Bytes of the upload `key` stored so far (0 when unknown); complete when the blob exists.
    int64_t Committed(const std::string& key) const;
    /// Appends at `offset`, which must equal the committed size (INVALID_ARGUMENT otherwise).
    StatusOr<int64_t> Append(const std::string& key, const ContentDigest& d, int64_t offset, const std::string& data);
    /// Verifies the upload against `d` and publishes it; a mismatch deletes it (INVALID_ARGUMENT).
    Status Finish(const std::string& key, const ContentDigest& d);

    /// Stores bytes or a file (checkpoints, results) and returns the digest.
    StatusOr<ContentDigest> PutFile(const std::filesystem::path& file);
    /// Copies a blob to `dest` (atomically), checking its digest on the way (DATA_LOSS if not).
    Status CopyTo(const ContentDigest& d, const std::filesystem::path& dest) const;

    int64_t max_blob_bytes() const { return max_blob_bytes_; }

private:
    std::filesystem::path PartialPath(const std::string& key) const;
    Status Publish(const std::filesystem::path& tmp, const ContentDigest& d);

    std::filesystem::path root_;
    int64_t max_blob_bytes_;
    mutable std::mutex mu_;
};

/// Parses "blobs/{hash}/{size}" or "uploads/{uuid}/blobs/{hash}/{size}"; `key` gets the upload id
/// + hash for uploads (empty for reads).
Status ParseBlobResource(const std::string& name, ContentDigest& d, std::string* key);

}  // namespace groomlight::server
