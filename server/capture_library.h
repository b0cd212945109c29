// Captures on the server: a manifest (path -> blob) checked for safe paths and present blobs,
// named by the digest of its canonical form, materialised once into captures/<hash>/ (hard
// links into the blob store) and validated in depth with the core's own checks (capture.json,
// every image decodes, sizes match cameras, strands load and project onto the masks) before it
// is accepted, so a job never starts on a capture that cannot fit.
#pragma once

#include <filesystem>
#include <set>
#include <string>

#include "core/base/digest.h"
#include "core/base/status.h"
#include "groomlight/v1/captures.pb.h"
#include "server/blob_store.h"

namespace groomlight::server {

/// Sorted by path, no duplicates, no absolute or '..' paths, valid digests. INVALID_ARGUMENT
/// names the entry (files[3].path).
Status CheckManifest(const v1::CaptureManifest& manifest);
/// sha256 of "path\0hash\0size\n" per file in path order.
ContentDigest CanonicalManifestDigest(const v1::CaptureManifest& manifest);

class CaptureLibrary {
public:
    CaptureLibrary(std::filesystem::path root, BlobStore& blobs) : root_(std::move(root)), blobs_(blobs) {}
    /// The folder of a capture (materialised on first use); errors name the file and field.
    StatusOr<std::filesystem::path> Materialise(const v1::CaptureManifest& manifest, const ContentDigest& digest);
    /// Removes (unless `dry_run`) the materialised folders, markers and leftovers of captures
    /// whose manifest hash is not in `keep`; returns how many captures' folders went.
    int RemoveUnreferenced(const std::set<std::string>& keep, bool dry_run);
    /// Deep validation of a materialised capture.
    static Status Validate(const std::filesystem::path& dir);

private:
    std::filesystem::path root_;
    BlobStore& blobs_;
};

}  // namespace groomlight::server
