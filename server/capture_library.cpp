#include "server/capture_library.h"

#include <fstream>
#include <mutex>

#include "core/base/strings.h"
#include "core/capture/manifest.h"
#include "core/scene/capture_validation.h"

namespace groomlight::server {

namespace fs = std::filesystem;

namespace {
std::mutex g_materialise_mu;  // two creates of one capture materialise it once
}

Status CheckManifest(const v1::CaptureManifest& m) {
    if (m.files_size() == 0) return absl::InvalidArgumentError("manifest.files: empty");
    bool has_capture_json = false;
    for (int i = 0; i < m.files_size(); ++i) {
        const v1::FileEntry& f = m.files(i);
        const std::string field = StrCat("manifest.files[", i, "]");
        const std::string& p = f.path();
        if (p.empty() || p.size() > 512 || p[0] == '/' || p.find('\\') != std::string::npos ||
            p.find('\0') != std::string::npos)
            return absl::InvalidArgumentError(StrCat(field, ".path: '", p, "' must be a relative '/'-separated path"));
        for (const auto& part : fs::path(p))
            if (part == ".." || part == "." || part.empty())
                return absl::InvalidArgumentError(StrCat(field, ".path: '", p, "' must not contain '.' or '..'"));
        if (i > 0 && !(m.files(i - 1).path() < p))
            return absl::InvalidArgumentError(
                StrCat(field, ".path: '", p, "' is out of order or repeated (files sorted by path)"));
        if (!IsSha256Hex(f.digest().hash()) || f.digest().size_bytes() < 0)
            return absl::InvalidArgumentError(
                StrCat(field, ".digest: expected 64 lowercase hex digits and a size >= 0"));
        has_capture_json |= p == "capture.json";
    }
    if (!has_capture_json) return absl::InvalidArgumentError("manifest.files: no capture.json at the top level");
    return Status();
}

ContentDigest CanonicalManifestDigest(const v1::CaptureManifest& m) {
    Sha256 h;
    for (const v1::FileEntry& f : m.files()) {
        h.Update(f.path());
        h.Update(std::string_view("\0", 1));
        h.Update(f.digest().hash());
        h.Update(std::string_view("\0", 1));
        h.Update(StrCat(f.digest().size_bytes(), "\n"));
    }
    int64_t total = 0;
    for (const v1::FileEntry& f : m.files()) total += f.digest().size_bytes();
    return {h.HexDigest(), total};
}

StatusOr<fs::path> CaptureLibrary::Materialise(const v1::CaptureManifest& m, const ContentDigest& digest) {
    std::lock_guard lock(g_materialise_mu);
    fs::path dir = root_ / digest.hash;
    std::error_code ec;
    if (fs::exists(dir / ".complete", ec)) return dir;
    fs::path tmp = root_ / (digest.hash + ".partial");
    fs::remove_all(tmp, ec);
    for (int i = 0; i < m.files_size(); ++i) {
        const v1::FileEntry& f = m.files(i);
        ContentDigest d{f.digest().hash(), f.digest().size_bytes()};
        fs::path dest = tmp / f.path();
        fs::create_directories(dest.parent_path(), ec);
        // Blobs are immutable, so a hard link is as good as a copy and costs nothing.
        fs::create_hard_link(blobs_.PathOf(d), dest, ec);
        if (ec) {
            ec.clear();
            fs::copy_file(blobs_.PathOf(d), dest, ec);
        }
        if (ec)
            return absl::InternalError(StrCat("materialise manifest.files[", i, "] '", f.path(), "': ", ec.message()));
    }
    { std::ofstream(tmp / ".complete") << digest.hash << "\n"; }
    fs::remove_all(dir, ec);
    fs::rename(tmp, dir, ec);
    if (ec) return absl::InternalError(StrCat("materialise capture: ", ec.message()));
    return dir;
}

Status CaptureLibrary::Validate(const fs::path& dir) {
    // The checks `capture check` and the fit run: every image and mask decodes at its camera's
    // size, strands load and project onto the masks, images are not black, lights see hair.
    // Reported without the server's path of the capture.
    capture::ManifestReport report;
    auto cap = scene::ValidateCapture(dir, scene::CheckLevel::kDeep, &report);
    if (cap.ok()) return Status();
    if (report.ok()) return absl::InvalidArgumentError(std::string(cap.status().message()));
    return report.ToStatus("capture");
}

}  // namespace groomlight::server
