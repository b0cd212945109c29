#include "server/capture_library.h"

#include <mutex>
#include <set>

#include "core/base/binary_reader.h"
#include "core/base/strings.h"
#include "core/capture/manifest.h"
#include "core/scene/capture_validation.h"

namespace groomlight::server {

namespace fs = std::filesystem;

namespace {
std::mutex g_materialise_mu;  // two creates of one capture materialise it once
}

namespace {

// What is wrong with one manifest path ("" when nothing): it must be relative, canonical and
// portable, and no component may be hidden (names starting with '.' are the server's own).
std::string PathProblem(const std::string& p) {
    if (p.empty() || p.size() > 512) return "must be 1 to 512 bytes";
    if (p[0] == '/') return "must be relative";
    if (p.find('\\') != std::string::npos || p.find('\0') != std::string::npos)
        return "must be '/'-separated without NUL";
    if (p.find("//") != std::string::npos || p.back() == '/') return "must not contain empty components ('a//b', 'a/')";
    size_t start = 0;
    while (start <= p.size()) {
        size_t end = p.find('/', start);
        if (end == std::string::npos) end = p.size();
        std::string_view part(p.data() + start, end - start);
        if (part == "." || part == "..") return "must not contain '.' or '..'";
        if (part[0] == '.') return StrCat("component '", part, "' is hidden; names starting with '.' are reserved");
        if (part.size() > 255) return "has a component over 255 bytes";
        start = end + 1;
    }
    return "";
}

}  // namespace

Status CheckManifest(const v1::CaptureManifest& m) {
    if (m.files_size() == 0) return absl::InvalidArgumentError("manifest.files: empty");
    bool has_capture_json = false;
    std::set<std::string_view> paths;
    for (int i = 0; i < m.files_size(); ++i) {
        const v1::FileEntry& f = m.files(i);
        const std::string field = StrCat("manifest.files[", i, "]");
        const std::string& p = f.path();
        if (std::string problem = PathProblem(p); !problem.empty())
            return absl::InvalidArgumentError(StrCat(field, ".path: '", p, "' ", problem));
        if (i > 0 && !(m.files(i - 1).path() < p))
            return absl::InvalidArgumentError(
                StrCat(field, ".path: '", p, "' is out of order or repeated (files sorted by path)"));
        if (!IsSha256Hex(f.digest().hash()) || f.digest().size_bytes() < 0)
            return absl::InvalidArgumentError(
                StrCat(field, ".digest: expected 64 lowercase hex digits and a size >= 0"));
        has_capture_json |= p == "capture.json";
        paths.insert(p);
    }
    // A file cannot also be a folder of another ("a" and "a/b").
    for (int i = 0; i < m.files_size(); ++i) {
        const std::string& p = m.files(i).path();
        for (size_t slash = p.find('/'); slash != std::string::npos; slash = p.find('/', slash + 1))
            if (paths.count(std::string_view(p).substr(0, slash)))
                return absl::InvalidArgumentError(StrCat("manifest.files[", i, "].path: '", p, "' lies under '",
                                                         p.substr(0, slash), "', which is a file"));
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

// The folder holds the manifest's files and nothing else: its completion marker is a sibling
// (captures/<hash>.complete), so no manifest entry can name it or be written through.
StatusOr<fs::path> CaptureLibrary::Materialise(const v1::CaptureManifest& m, const ContentDigest& digest) {
    std::lock_guard lock(g_materialise_mu);
    const fs::path dir = root_ / digest.hash, marker = root_ / (digest.hash + ".complete");
    std::error_code ec;
    if (fs::exists(marker, ec) && fs::is_directory(dir, ec)) return dir;
    fs::path tmp = root_ / (digest.hash + ".partial");
    fs::remove_all(tmp, ec);
    for (int i = 0; i < m.files_size(); ++i) {
        const v1::FileEntry& f = m.files(i);
        ContentDigest d{f.digest().hash(), f.digest().size_bytes()};
        fs::path dest = tmp / f.path();
        fs::create_directories(dest.parent_path(), ec);
        // Blobs are immutable and read-only, so a hard link is as good as a copy and costs nothing.
        fs::create_hard_link(blobs_.PathOf(d), dest, ec);
        if (ec) {
            ec.clear();
            fs::copy_file(blobs_.PathOf(d), dest, ec);
        }
        if (ec)
            return absl::InternalError(StrCat("materialise manifest.files[", i, "] '", f.path(), "': ", ec.message()));
    }
    fs::remove_all(dir, ec);
    fs::rename(tmp, dir, ec);
    if (ec) return absl::InternalError(StrCat("materialise capture: ", ec.message()));
    std::string text = digest.hash + "\n";
    GROOMLIGHT_RETURN_IF_ERROR(WriteFileBytesAtomically(marker, text.data(), text.size()));
    return dir;
}

int CaptureLibrary::RemoveUnreferenced(const std::set<std::string>& keep, bool dry_run) {
    std::lock_guard lock(g_materialise_mu);
    std::error_code ec;
    int removed = 0;
    std::vector<fs::path> doomed;
    for (const auto& e : fs::directory_iterator(root_, ec)) {
        const std::string name = e.path().filename().string();
        const std::string hash = name.substr(0, name.find('.'));  // <hash>, <hash>.complete, <hash>.partial
        if (!IsSha256Hex(hash) || keep.count(hash)) continue;
        doomed.push_back(e.path());
        removed += e.is_directory(ec) && name == hash;
    }
    if (!dry_run)
        for (const fs::path& p : doomed) fs::remove_all(p, ec);
    return removed;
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
