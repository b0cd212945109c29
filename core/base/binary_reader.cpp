#include "core/base/binary_reader.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "core/base/strings.h"

namespace groomlight {

StatusOr<std::vector<uint8_t>> ReadFileBytes(const std::filesystem::path& path, uint64_t max_bytes) {
    const std::string name = path.string();
    // O_NONBLOCK: opening a FIFO with no writer must not hang; it is refused below.
    int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        int err = errno;
        if (err == ENOENT) return absl::NotFoundError(StrCat("file '", name, "': not found"));
        return absl::PermissionDeniedError(StrCat("file '", name, "': cannot be opened: ", std::strerror(err)));
    }
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        bool dir = S_ISDIR(st.st_mode);
        ::close(fd);
        return absl::InvalidArgumentError(
            StrCat("file '", name, "': ", dir ? "is a directory, expected a file" : "is not a regular file"));
    }
    if (static_cast<uint64_t>(st.st_size) > max_bytes) {
        ::close(fd);
        return absl::ResourceExhaustedError(
            StrCat("file '", name, "': ", st.st_size, " bytes is over the limit of ", max_bytes, " bytes"));
    }
    std::vector<uint8_t> bytes(static_cast<size_t>(st.st_size));
    size_t done = 0;
    while (done < bytes.size()) {
        ssize_t n = ::read(fd, bytes.data() + done, bytes.size() - done);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            int err = n < 0 ? errno : 0;
            ::close(fd);
            return absl::DataLossError(StrCat("file '", name, "': read failed at byte ", done,
                                              err ? StrCat(": ", std::strerror(err)) : std::string(" (file shrank)")));
        }
        done += static_cast<size_t>(n);
    }
    ::close(fd);
    return bytes;
}

bool PathIsInside(const std::filesystem::path& root, const std::filesystem::path& path) {
    std::error_code ec;
    const std::filesystem::path r = std::filesystem::weakly_canonical(root, ec);
    if (ec) return false;
    const std::filesystem::path p = std::filesystem::weakly_canonical(path, ec);
    if (ec) return false;
    return std::mismatch(r.begin(), r.end(), p.begin(), p.end()).first == r.end();
}

Status WriteFileBytesAtomically(const std::filesystem::path& path, const void* data, size_t size) {
    std::filesystem::path tmp = path;
    tmp += ".tmp-" + std::to_string(::getpid());
    int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd < 0) {
        return absl::PermissionDeniedError(StrCat("file '", path.string(), "': cannot create: ", std::strerror(errno)));
    }
    const auto* p = static_cast<const uint8_t*>(data);
    size_t left = size;
    while (left > 0) {
        ssize_t n = ::write(fd, p, left);
        if (n < 0) {
            if (errno == EINTR) continue;
            int err = errno;
            ::close(fd);
            ::unlink(tmp.c_str());
            return absl::DataLossError(StrCat("file '", path.string(), "': write failed: ", std::strerror(err)));
        }
        p += n;
        left -= static_cast<size_t>(n);
    }
    if (::fsync(fd) != 0 || ::close(fd) != 0) {
        ::unlink(tmp.c_str());
        return absl::DataLossError(StrCat("file '", path.string(), "': fsync failed"));
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        int err = errno;
        ::unlink(tmp.c_str());
        return absl::DataLossError(StrCat("file '", path.string(), "': rename failed: ", std::strerror(err)));
    }
    return FsyncDirectory(path.has_parent_path() ? path.parent_path() : std::filesystem::path("."));
}

Status FsyncDirectory(const std::filesystem::path& dir) {
    int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
    if (fd < 0)
        return absl::DataLossError(StrCat("directory '", dir.string(), "': cannot open: ", std::strerror(errno)));
    int rc = ::fsync(fd);
    int err = errno;
    ::close(fd);
    if (rc != 0)
        return absl::DataLossError(StrCat("directory '", dir.string(), "': fsync failed: ", std::strerror(err)));
    return Status();
}

Status BinaryReader::Require(size_t count, std::string_view what) const {
    if (count > remaining()) {
        return Error(what, StrCat("expected ", count, " bytes, but the file ends at byte ", bytes_.size()));
    }
    return Status();
}

Status BinaryReader::ExpectMagic(std::string_view magic, std::string_view kind) {
    std::vector<char> got;
    GROOMLIGHT_RETURN_IF_ERROR(ReadArray(magic.size(), "magic", got));
    if (std::string_view(got.data(), got.size()) != magic)
        return absl::InvalidArgumentError(StrCat(label_, ": not ", kind, " (bad magic)"));
    return Status();
}

Status BinaryReader::ExpectEnd() const {
    if (offset_ != bytes_.size()) {
        return Error("end of data",
                     StrCat("expected the file to end here, but ", remaining(), " trailing bytes follow"));
    }
    return Status();
}

Status BinaryReader::Error(std::string_view what, std::string_view expected) const {
    return ErrorAt(offset_, what, expected);
}

Status BinaryReader::ErrorAt(size_t offset, std::string_view what, std::string_view expected) const {
    return absl::InvalidArgumentError(StrCat(label_, ": byte offset ", offset, ": ", what, ": ", expected));
}

}  // namespace groomlight
