#include "server/blob_store.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <vector>

#include "core/base/binary_reader.h"
#include "core/base/digest.h"
#include "core/base/strings.h"

namespace groomlight::server {

namespace fs = std::filesystem;

namespace {

Status WriteAll(int fd, const char* p, size_t n, const fs::path& path) {
    while (n > 0) {
        ssize_t w = ::write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR) continue;
            if (errno == ENOSPC || errno == EFBIG || errno == EDQUOT)
                return absl::ResourceExhaustedError(StrCat("blob store: ", std::strerror(errno)));
            return absl::DataLossError(StrCat("blob store: write '", path.string(), "': ", std::strerror(errno)));
        }
        p += w;
        n -= size_t(w);
    }
    return Status();
}

bool ValidUploadId(const std::string& s) {
    if (s.empty() || s.size() > 64) return false;
    for (char c : s)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_')) return false;
    return true;
}

}  // namespace

Status ParseBlobResource(const std::string& name, ContentDigest& d, std::string* key) {
    std::vector<std::string> parts;
    size_t start = 0;
    while (true) {
        size_t slash = name.find('/', start);
        parts.push_back(name.substr(start, slash == std::string::npos ? std::string::npos : slash - start));
        if (slash == std::string::npos) break;
        start = slash + 1;
    }
    size_t base = 0;
    if (key) {
        if (parts.size() != 5 || parts[0] != "uploads" || !ValidUploadId(parts[1]))
            return absl::InvalidArgumentError(
                StrCat("resource_name '", name, "': expected uploads/{uuid}/blobs/{hash}/{size}"));
        base = 2;
    } else if (parts.size() != 3) {
        return absl::InvalidArgumentError(StrCat("resource_name '", name, "': expected blobs/{hash}/{size}"));
    }
    if (parts[base] != "blobs" || !IsSha256Hex(parts[base + 1]) || parts[base + 2].empty() ||
        parts[base + 2].size() > 15 || parts[base + 2].find_first_not_of("0123456789") != std::string::npos)
        return absl::InvalidArgumentError(
            StrCat("resource_name '", name, "': bad digest (64 lowercase hex digits and a decimal size)"));
    d.hash = parts[base + 1];
    d.size = std::stoll(parts[base + 2]);
    if (key) *key = parts[1] + "_" + d.hash;
    return Status();
}

BlobStore::BlobStore(fs::path root, int64_t max_blob_bytes) : root_(std::move(root)), max_blob_bytes_(max_blob_bytes) {}

Status BlobStore::Init(std::chrono::seconds partial_max_age) {
    std::error_code ec;
    fs::create_directories(root_ / "cas", ec);
    fs::create_directories(root_ / "uploads", ec);
    fs::create_directories(root_ / "tmp", ec);
    if (ec) return absl::PermissionDeniedError(StrCat("blob store '", root_.string(), "': ", ec.message()));
    // Temporaries of an interrupted publish are never valid blobs; recent partial uploads are
    // kept (they resume), abandoned ones expire.
    for (const auto& e : fs::directory_iterator(root_ / "tmp", ec)) fs::remove(e.path(), ec);
    ExpirePartials(partial_max_age);
    return Status();
}

int BlobStore::ExpirePartials(std::chrono::seconds max_age) {
    std::lock_guard lock(mu_);
    std::error_code ec;
    const auto now = fs::file_time_type::clock::now();
    int removed = 0;
    for (const auto& e : fs::directory_iterator(root_ / "uploads", ec)) {
        auto written = fs::last_write_time(e.path(), ec);
        if (!ec && now - written > max_age && fs::remove(e.path(), ec)) ++removed;
    }
    return removed;
}

void BlobStore::Touch(const ContentDigest& d) {
    std::lock_guard lock(mu_);
    TouchLocked(d);
}

void BlobStore::TouchLocked(const ContentDigest& d) {
    ::utimensat(AT_FDCWD, PathOf(d).c_str(), nullptr, 0);  // a missing blob stays missing
}

BlobStore::Sweep BlobStore::SweepUnreferenced(const std::set<std::string>& keep, std::chrono::seconds min_age,
                                              bool dry_run) {
    // Under the store's lock: an upload of the same content cannot publish between the age
    // check and the removal.
    std::lock_guard lock(mu_);
    Sweep sweep;
    std::error_code ec;
    const auto now = fs::file_time_type::clock::now();
    for (const auto& shard : fs::directory_iterator(root_ / "cas", ec))
        for (const auto& e : fs::directory_iterator(shard.path(), ec)) {
            const std::string hash = e.path().filename().string();
            const auto written = fs::last_write_time(e.path(), ec);
            if (ec || keep.count(hash) || now - written <= min_age) {
                ++sweep.kept;
                continue;
            }
            const auto size = int64_t(fs::file_size(e.path(), ec));
            if (!dry_run && !fs::remove(e.path(), ec)) {
                ++sweep.kept;
                continue;
            }
            ++sweep.removed;
            sweep.bytes += ec ? 0 : size;
            sweep.removed_hashes.push_back(hash);
        }
    return sweep;
}

std::string UploadKey(const std::string& principal, const std::string& resource_key) {
    Sha256 h;
    h.Update(principal);
    return h.HexDigest().substr(0, 16) + "_" + resource_key;
}

fs::path BlobStore::PathOf(const ContentDigest& d) const { return root_ / "cas" / d.hash.substr(0, 2) / d.hash; }

bool BlobStore::Has(const ContentDigest& d) const {
    std::error_code ec;
    auto p = PathOf(d);
    return fs::is_regular_file(p, ec) && int64_t(fs::file_size(p, ec)) == d.size;
}

fs::path BlobStore::PartialPath(const std::string& key) const { return root_ / "uploads" / (key + ".partial"); }
fs::path BlobStore::DonePath(const std::string& key) const { return root_ / "uploads" / (key + ".done"); }

int64_t BlobStore::Committed(const std::string& key) const {
    std::error_code ec;
    auto size = fs::file_size(PartialPath(key), ec);
    return ec ? 0 : int64_t(size);
}

namespace {

// Fails unless the file holds `expected` at `offset`: the overlap of two writers of one upload.
Status CompareStored(const fs::path& p, int64_t offset, std::string_view expected) {
    int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC);
    std::string stored(expected.size(), '\0');
    ssize_t n = fd < 0 ? -1 : ::pread(fd, stored.data(), stored.size(), offset);
    if (fd >= 0) ::close(fd);
    if (n != ssize_t(expected.size()) || stored != expected)
        return absl::InvalidArgumentError(
            StrCat("bytes at write_offset ", offset, " differ from those already uploaded for this digest"));
    return Status();
}

}  // namespace

StatusOr<int64_t> BlobStore::Append(const std::string& key, const ContentDigest& d, int64_t offset,
                                    const std::string& data) {
    std::lock_guard lock(mu_);
    if (d.size > max_blob_bytes_)
        return absl::ResourceExhaustedError(
            StrCat("blob of ", d.size, " bytes exceeds the server's limit of ", max_blob_bytes_));
    const int64_t committed = Committed(key);
    std::error_code ec;
    // Also at offset 0: a latecomer must not start a fresh partial under a key just completed,
    // or writers still streaming that key would find it shrunk under them.
    if (committed == 0 && fs::exists(DonePath(key), ec) && Has(d))
        return absl::AlreadyExistsError("a concurrent upload under this key has completed the blob");
    if (offset < 0 || offset > committed)
        return absl::InvalidArgumentError(
            StrCat("write_offset ", offset, " does not continue the upload (committed_size ", committed, ")"));
    if (offset + int64_t(data.size()) > d.size)
        return absl::InvalidArgumentError(StrCat("upload exceeds the digest's size_bytes ", d.size));
    fs::path p = PartialPath(key);
    const size_t skip = size_t(std::min<int64_t>(committed - offset, int64_t(data.size())));
    if (skip > 0) GROOMLIGHT_RETURN_IF_ERROR(CompareStored(p, offset, std::string_view(data).substr(0, skip)));
    if (skip == data.size()) return committed;
    int fd = ::open(p.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
    if (fd < 0) return absl::InternalError(StrCat("blob store: cannot open an upload: ", std::strerror(errno)));
    Status s = WriteAll(fd, data.data() + skip, data.size() - skip, p);
    if (::close(fd) != 0 && s.ok()) s = absl::DataLossError(StrCat("blob store: close: ", std::strerror(errno)));
    GROOMLIGHT_RETURN_IF_ERROR(s);
    return committed + int64_t(data.size() - skip);
}

Status BlobStore::Publish(const fs::path& tmp, const ContentDigest& d) {
    fs::path dest = PathOf(d);
    std::error_code ec;
    fs::create_directories(dest.parent_path(), ec);
    // Read-only: a capture's folder links to its blobs, and nothing may write through a link.
    int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 || ::fchmod(fd, 0444) != 0 || ::fsync(fd) != 0) {
        if (fd >= 0) ::close(fd);
        return absl::DataLossError(StrCat("blob store: fsync '", tmp.string(), "'"));
    }
    ::close(fd);
    if (::rename(tmp.c_str(), dest.c_str()) != 0)
        return absl::DataLossError(StrCat("blob store: rename: ", std::strerror(errno)));
    return FsyncDirectory(dest.parent_path());
}

Status BlobStore::Finish(const std::string& key, const ContentDigest& d) {
    std::lock_guard lock(mu_);
    fs::path p = PartialPath(key);
    std::error_code ec;
    if (!fs::exists(p, ec) && fs::exists(DonePath(key), ec) && Has(d)) return Status();  // a concurrent finish
    if (!fs::exists(p, ec)) {
        if (d.size != 0)
            return absl::NotFoundError(
                StrCat("blobs/", d.hash, "/", d.size, ": no upload in progress; send its bytes before finish_write"));
        int fd = ::open(p.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0600);  // the empty blob
        if (fd < 0 || ::close(fd) != 0) return absl::ResourceExhaustedError("blob store: cannot create an upload");
    }
    auto got = DigestOfFile(p);
    if (!got.ok()) return absl::DataLossError("blob store: cannot read the upload back");
    if (got->size != d.size || got->hash != d.hash) {
        fs::remove(p, ec);
        return absl::InvalidArgumentError(StrCat("DIGEST_MISMATCH: the uploaded bytes have sha256 ", got->hash,
                                                 " and size ", got->size, ", not the named ", d.hash, "/", d.size,
                                                 "; nothing stored"));
    }
    if (Has(d)) {
        fs::remove(p, ec);
    } else {
        GROOMLIGHT_RETURN_IF_ERROR(Publish(p, d));
    }
    // Writers of this key still streaming learn that it is complete (expires with the partials).
    int fd = ::open(DonePath(key).c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0600);
    if (fd >= 0) ::close(fd);
    return Status();
}

StatusOr<ContentDigest> BlobStore::PutFile(const fs::path& file) {
    GROOMLIGHT_ASSIGN_OR_RETURN(ContentDigest d, DigestOfFile(file));
    std::lock_guard lock(mu_);
    if (Has(d)) {
        TouchLocked(d);  // used again: its age for garbage collection starts again
        return d;
    }
    fs::path tmp = root_ / "tmp" / (d.hash + ".put");
    std::error_code ec;
    fs::copy_file(file, tmp, fs::copy_options::overwrite_existing, ec);
    if (ec) return absl::ResourceExhaustedError(StrCat("blob store: copy '", file.string(), "': ", ec.message()));
    GROOMLIGHT_RETURN_IF_ERROR(Publish(tmp, d));
    return d;
}

Status BlobStore::CopyTo(const ContentDigest& d, const fs::path& dest) const {
    fs::path src = PathOf(d);
    GROOMLIGHT_ASSIGN_OR_RETURN(ContentDigest got, DigestOfFile(src));
    if (got != d) return absl::DataLossError(StrCat("stored blob ", d.hash, " fails its checksum"));
    fs::path tmp = dest;
    tmp += ".tmp";
    std::error_code ec;
    fs::create_directories(dest.parent_path(), ec);
    fs::copy_file(src, tmp, fs::copy_options::overwrite_existing, ec);
    if (ec) return absl::ResourceExhaustedError(StrCat("copy to '", dest.string(), "': ", ec.message()));
    // The copy is the caller's to change; the blob it came from stays read-only.
    fs::permissions(
        tmp, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read | fs::perms::others_read, ec);
    fs::rename(tmp, dest, ec);
    if (ec) return absl::InternalError(StrCat("rename to '", dest.string(), "': ", ec.message()));
    return Status();
}

}  // namespace groomlight::server
