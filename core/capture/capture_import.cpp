#include "core/capture/capture_import.h"

#include <cmath>
#include <set>

#include "core/base/strings.h"
#include "core/capture/camera_formats.h"
#include "core/geometry/strand_io.h"

namespace groomlight::capture {
namespace fs = std::filesystem;

namespace {

std::string Substitute(std::string pattern, const std::string& key, const std::string& value) {
    for (size_t at = pattern.find(key); at != std::string::npos; at = pattern.find(key, at + value.size()))
        pattern.replace(at, key.size(), value);
    return pattern;
}

// `from` placed at `out/relative`: a hard link when allowed and possible, else a copy.
Status Place(const fs::path& from, const fs::path& out, const std::string& relative, bool copy,
             const std::string& option) {
    std::error_code ec;
    if (!fs::is_regular_file(from, ec))
        return absl::NotFoundError(StrCat(option, ": '", from.string(), "' is not a readable file"));
    const fs::path to = out / relative;
    fs::create_directories(to.parent_path(), ec);
    if (!copy) {
        fs::create_hard_link(from, to, ec);
        if (!ec) return Status();
        ec.clear();
    }
    fs::copy_file(from, to, fs::copy_options::overwrite_existing, ec);
    if (ec) return absl::PermissionDeniedError(StrCat(option, ": cannot copy '", from.string(), "': ", ec.message()));
    return Status();
}

Status CheckUnique(const std::vector<std::string>& ids, const std::string& option) {
    std::set<std::string> seen;
    for (const std::string& id : ids) {
        if (id.empty() || id.find('/') != std::string::npos || id[0] == '.')
            return absl::InvalidArgumentError(StrCat(option, ": id '", id, "' cannot name a file"));
        if (!seen.insert(id).second) return absl::InvalidArgumentError(StrCat(option, ": id '", id, "' twice"));
    }
    return Status();
}

// The frames: every (camera, light) whose image exists, linked as images/CAMERA_LIGHT.ext.
StatusOr<size_t> PlaceFrames(const ImportOptions& o, const fs::path& out, Capture& cap) {
    size_t missing = 0;
    for (size_t c = 0; c < cap.cameras.size(); ++c) {
        std::string mask;
        if (!o.masks.empty()) {
            const fs::path from = Substitute(o.masks, "{camera}", cap.cameras[c].id);
            mask = StrCat("masks/", cap.cameras[c].id, from.extension().string());
            GROOMLIGHT_RETURN_IF_ERROR(Place(from, out, mask, o.copy, "--masks"));
        }
        for (size_t l = 0; l < cap.lights.size(); ++l) {
            const fs::path from =
                Substitute(Substitute(o.frames, "{camera}", cap.cameras[c].id), "{light}", cap.lights[l].id);
            std::error_code ec;
            if (!fs::exists(from, ec)) {
                ++missing;
                continue;
            }
            Frame f;
            f.camera = c;
            f.light = l;
            f.image = StrCat("images/", cap.cameras[c].id, "_", cap.lights[l].id, from.extension().string());
            f.mask = mask;
            GROOMLIGHT_RETURN_IF_ERROR(Place(from, out, f.image, o.copy, "--frames"));
            cap.frames.push_back(f);
        }
    }
    if (cap.frames.empty())
        return absl::NotFoundError(
            StrCat("--frames '", o.frames, "': no image for any camera and light (e.g. '",
                   Substitute(Substitute(o.frames, "{camera}", cap.cameras[0].id), "{light}", cap.lights[0].id), "')"));
    return missing;
}

}  // namespace

namespace {

// Marks the frames lit from behind the hair (ImportOptions::back_lit_degrees); returns how many.
StatusOr<size_t> MarkBackLit(Capture& cap, const ImportOptions& o) {
    if (o.back_lit_degrees >= 180) return size_t{0};
    auto strands = geometry::ReadStrandsInMeters(o.strands, o.scale_to_meters);
    if (!strands.ok()) return Status(strands.status().code(), StrCat("--strands: ", strands.status().message()));
    Vec3d centre{0, 0, 0};
    for (const Vec3f& p : strands->points) centre = centre + Vec3d(p) / double(strands->points.size());
    const double limit = std::cos(o.back_lit_degrees * M_PI / 180);
    size_t marked = 0;
    for (Frame& f : cap.frames) {
        const Vec3d to_camera = Normalize(cap.cameras[f.camera].Position() - centre);
        const Vec3d to_light = Normalize(cap.lights[f.light].position - centre);
        f.back_lit = Dot(to_camera, to_light) < limit;
        marked += f.back_lit;
    }
    return marked;
}

}  // namespace

StatusOr<ImportReport> ImportCapture(const ImportOptions& o, const fs::path& out) {
    if (o.frames.find("{camera}") == std::string::npos || o.frames.find("{light}") == std::string::npos)
        return absl::InvalidArgumentError(StrCat("--frames '", o.frames, "': needs both {camera} and {light}"));
    std::error_code ec;
    if (fs::exists(out, ec) && !fs::is_empty(out, ec))
        return absl::AlreadyExistsError(StrCat("-o '", out.string(), "': not empty"));
    Capture cap;
    cap.directory = out;
    auto cams = ReadCameras(o.cameras);
    if (!cams.ok()) return Status(cams.status().code(), StrCat("--cameras: ", cams.status().message()));
    cap.cameras = std::move(*cams);
    auto lights = ReadLightTable(o.lights, o.default_intensity);
    if (!lights.ok()) return Status(lights.status().code(), StrCat("--lights: ", lights.status().message()));
    cap.lights = std::move(*lights);
    if (cap.cameras.empty()) return absl::InvalidArgumentError("--cameras: no cameras");
    std::vector<std::string> ids;
    for (const Camera& c : cap.cameras) ids.push_back(c.id);
    GROOMLIGHT_RETURN_IF_ERROR(CheckUnique(ids, "--cameras"));
    ids.clear();
    for (const PointLight& l : cap.lights) ids.push_back(l.id);
    GROOMLIGHT_RETURN_IF_ERROR(CheckUnique(ids, "--lights"));
    fs::create_directories(out, ec);
    if (ec) return absl::PermissionDeniedError(StrCat("-o '", out.string(), "': ", ec.message()));
    GROOMLIGHT_ASSIGN_OR_RETURN(size_t missing, PlaceFrames(o, out, cap));
    cap.hair.strands = "hair" + o.strands.extension().string();
    cap.hair.scale_to_meters = o.scale_to_meters;
    cap.hair.radius = o.radius;
    cap.hair.curve_basis = o.curve_basis;
    GROOMLIGHT_RETURN_IF_ERROR(Place(o.strands, out, cap.hair.strands, o.copy, "--strands"));
    if (!o.head.empty()) {
        cap.head = HeadReference{"head" + o.head.extension().string(), o.scale_to_meters, o.head_albedo};
        GROOMLIGHT_RETURN_IF_ERROR(Place(o.head, out, cap.head->mesh, o.copy, "--head"));
    }
    cap.splits.test_cameras = o.test_cameras;
    cap.splits.test_lights = o.test_lights;
    GROOMLIGHT_ASSIGN_OR_RETURN(size_t back_lit, MarkBackLit(cap, o));
    GROOMLIGHT_RETURN_IF_ERROR(WriteCaptureManifest(cap));
    return ImportReport{cap.cameras.size(), cap.lights.size(), cap.frames.size(), missing, back_lit};
}

}  // namespace groomlight::capture
