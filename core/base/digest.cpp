#include "core/base/digest.h"

#include <openssl/evp.h>

#include <cstdio>
#include <fstream>
#include <vector>

#include "core/base/strings.h"

namespace groomlight {

struct Sha256::Impl {
    EVP_MD_CTX* ctx = nullptr;
};

Sha256::Sha256() : impl_(std::make_unique<Impl>()) {
    impl_->ctx = EVP_MD_CTX_new();
    EVP_DigestInit_ex(impl_->ctx, EVP_sha256(), nullptr);
}

Sha256::~Sha256() { EVP_MD_CTX_free(impl_->ctx); }

void Sha256::Update(const void* data, size_t size) { EVP_DigestUpdate(impl_->ctx, data, size); }

std::string Sha256::HexDigest() {
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned int n = 0;
    EVP_DigestFinal_ex(impl_->ctx, md, &n);
    std::string hex(size_t(n) * 2, '0');
    static const char* kHex = "0123456789abcdef";
    for (unsigned int i = 0; i < n; ++i) {
        hex[2 * i] = kHex[md[i] >> 4];
        hex[2 * i + 1] = kHex[md[i] & 15];
    }
    return hex;
}

ContentDigest DigestOfBytes(std::string_view bytes) {
    Sha256 h;
    h.Update(bytes);
    return {h.HexDigest(), int64_t(bytes.size())};
}

StatusOr<ContentDigest> DigestOfFile(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return absl::NotFoundError(StrCat("file '", path.string(), "': cannot open"));
    Sha256 h;
    std::vector<char> buf(1 << 20);
    int64_t size = 0;
    while (in) {
        in.read(buf.data(), std::streamsize(buf.size()));
        std::streamsize n = in.gcount();
        if (n > 0) {
            h.Update(buf.data(), size_t(n));
            size += n;
        }
    }
    if (in.bad()) return absl::DataLossError(StrCat("file '", path.string(), "': read failed"));
    return ContentDigest{h.HexDigest(), size};
}

bool IsSha256Hex(std::string_view hash) {
    if (hash.size() != 64) return false;
    for (char c : hash)
        if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
    return true;
}

}  // namespace groomlight
