// SHA-256 content digests (OpenSSL's EVP), the names of blobs in the service's store and of
// captures (the digest of their canonical manifest).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

#include "core/base/status.h"

namespace groomlight {

struct ContentDigest {
    std::string hash;  ///< 64 lowercase hex digits
    int64_t size = 0;
    bool operator==(const ContentDigest&) const = default;
};

/// Incremental SHA-256.
class Sha256 {
public:
    Sha256();
    ~Sha256();
    Sha256(const Sha256&) = delete;
    Sha256& operator=(const Sha256&) = delete;
    void Update(const void* data, size_t size);
    void Update(std::string_view s) { Update(s.data(), s.size()); }
    std::string HexDigest();  ///< finishes; the object is then spent

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

ContentDigest DigestOfBytes(std::string_view bytes);
StatusOr<ContentDigest> DigestOfFile(const std::filesystem::path& path);
/// 64 lowercase hex digits.
bool IsSha256Hex(std::string_view hash);

}  // namespace groomlight
