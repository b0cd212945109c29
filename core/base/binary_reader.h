// Bounds-checked little-endian reading of a whole file held in memory. Every failure names the
// file, the byte offset and what was expected, so that strand readers never crash on truncated
// or corrupted input and never allocate from a count they have not checked against the size.
#pragma once

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "core/base/status.h"
#include "core/base/strings.h"

namespace groomlight {

/// Files larger than this are refused before any allocation unless a caller allows more.
inline constexpr uint64_t kMaxReadFileBytes = uint64_t{4} << 30;

/// Reads the whole file; NOT_FOUND when it does not exist, with the path in the message.
/// Only regular files are read (a FIFO or device would block or never end), and only up to
/// `max_bytes`, so a hostile path bounds its own cost.
StatusOr<std::vector<uint8_t>> ReadFileBytes(const std::filesystem::path& path, uint64_t max_bytes = kMaxReadFileBytes);

/// Whether `path`, links resolved, lies inside the folder `root` (links resolved too): a link
/// inside a capture may point anywhere, and what it reaches is what would be read.
bool PathIsInside(const std::filesystem::path& root, const std::filesystem::path& path);

/// Writes bytes to `path` through a temporary file, fsync, a rename and an fsync of the
/// directory, so a failed write or a crash never leaves a half-written file under the final name.
Status WriteFileBytesAtomically(const std::filesystem::path& path, const void* data, size_t size);

/// fsync of a directory: makes a rename or a new entry in it durable.
Status FsyncDirectory(const std::filesystem::path& dir);

/// Appends the bytes of a trivially copyable value (little-endian on our targets), for writers.
template <typename T>
void AppendBytes(std::vector<uint8_t>& out, const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    // Byte by byte rather than a range insert: g++ 12 at -O3 warns falsely (stringop-overflow)
    // on the inlined insert and resize.
    uint8_t bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    for (uint8_t b : bytes) out.push_back(b);
}

class BinaryReader {
public:
    BinaryReader(const std::vector<uint8_t>& bytes, std::string file_label)
        : bytes_(bytes), label_(std::move(file_label)) {}

    size_t offset() const { return offset_; }
    const std::string& label() const { return label_; }
    size_t size() const { return bytes_.size(); }
    size_t remaining() const { return bytes_.size() - offset_; }

    /// Moves to `offset`; an offset past the end is an error naming `what` (a header field).
    Status Seek(size_t offset, std::string_view what) {
        if (offset > bytes_.size()) {
            return Error(what,
                         StrCat("offset ", offset, " points past the end of the file (", bytes_.size(), " bytes)"));
        }
        offset_ = offset;
        return Status();
    }

    /// Reads one trivially copyable value (memcpy, so unaligned data is fine).
    template <typename T>
    StatusOr<T> Read(std::string_view what) {
        static_assert(std::is_trivially_copyable_v<T>);
        GROOMLIGHT_RETURN_IF_ERROR(Require(sizeof(T), what));
        T value;
        std::memcpy(&value, bytes_.data() + offset_, sizeof(T));
        offset_ += sizeof(T);
        return value;
    }

    /// Reads `count` values into `out` after checking that they fit in the rest of the file.
    template <typename T>
    Status ReadArray(size_t count, std::string_view what, std::vector<T>& out) {
        static_assert(std::is_trivially_copyable_v<T>);
        if (count > remaining() / sizeof(T)) {
            return Error(what,
                         "expected " + std::to_string(count) + " x " + std::to_string(sizeof(T)) + " bytes, but only " +
                             std::to_string(remaining()) + " bytes remain");
        }
        out.resize(count);
        if (count) std::memcpy(out.data(), bytes_.data() + offset_, count * sizeof(T));
        offset_ += count * sizeof(T);
        return Status();
    }

    /// Fails unless `count` more bytes are available.
    Status Require(size_t count, std::string_view what) const;

    /// Reads magic.size() bytes and fails, naming the file and `kind`, unless they equal `magic`.
    Status ExpectMagic(std::string_view magic, std::string_view kind);

    /// Fails unless the whole file has been consumed (trailing bytes are an error).
    Status ExpectEnd() const;

    /// An INVALID_ARGUMENT / DATA_LOSS status naming file, current offset and expectation.
    Status Error(std::string_view what, std::string_view expected) const;
    Status ErrorAt(size_t offset, std::string_view what, std::string_view expected) const;

private:
    const std::vector<uint8_t>& bytes_;
    std::string label_;
    size_t offset_ = 0;
};

}  // namespace groomlight
