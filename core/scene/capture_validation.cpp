#include "core/scene/capture_validation.h"

#include <cmath>
#include <set>
#include <string>

#include "core/base/strings.h"

namespace groomlight::scene {
namespace {

// A quarter of a camera's projected strand points at least must land inside its mask.
Status CheckStrandsProjectOntoMask(const capture::Capture& capture, size_t frame, const geometry::StrandSet& strands,
                                   const capture::Image& mask) {
    const capture::Camera& cam = capture.cameras[capture.frames[frame].camera];
    size_t inside = 0, projected = 0;
    for (size_t p = 0; p < strands.points.size(); p += 3) {
        auto px = cam.Project(Vec3d(strands.points[p]));
        if (!px) continue;
        int x = int(std::lround(px->x)), y = int(std::lround(px->y));
        if (x < 0 || y < 0 || x >= mask.width || y >= mask.height) continue;
        ++projected;
        inside += mask.at(x, y, 0) > 0.5f;
    }
    if (projected > 0 && inside >= projected / 4) return Status();
    return absl::InvalidArgumentError(
        StrCat("/frames/", frame, "/mask: the strands do not project onto the mask of camera '", cam.id, "' (", inside,
               " of ", projected, " projected points inside); check the calibration and strand units"));
}

double EnergyInMask(const capture::Image& image, const capture::Image& mask) {
    double sum = 0;
    for (int y = 0; y < image.height; ++y)
        for (int x = 0; x < image.width; ++x)
            if (mask.at(x, y, 0) > 0.5f) sum += image.at(x, y, 0) + image.at(x, y, 1) + image.at(x, y, 2);
    return sum;
}

// The deep level on a parsed capture: reads strands and frames, then CheckFitInputs.
Status CheckDeep(const capture::Capture& capture) {
    GROOMLIGHT_ASSIGN_OR_RETURN(geometry::StrandSet strands, LoadStrandsInMeters(capture));
    GROOMLIGHT_ASSIGN_OR_RETURN(FrameData frames, ReadFrames(capture));
    return CheckFitInputs(capture, strands, frames);
}

}  // namespace

Status CheckFitInputs(const capture::Capture& capture, const geometry::StrandSet& strands, const FrameData& frames) {
    std::set<std::string> checked;  // each mask file once
    std::vector<double> light_energy(capture.lights.size(), 0.0);
    for (size_t i = 0; i < capture.frames.size(); ++i) {
        const capture::Frame& f = capture.frames[i];
        if (checked.insert(f.mask).second)
            GROOMLIGHT_RETURN_IF_ERROR(CheckStrandsProjectOntoMask(capture, i, strands, frames.masks[i]));
        light_energy[f.light] += EnergyInMask(frames.images[i], frames.masks[i]);
    }
    bool all_black = true;
    for (double e : light_energy) all_black &= !(e > 0);
    if (all_black) return absl::InvalidArgumentError("every image is black inside the hair masks");
    for (size_t l = 0; l < light_energy.size(); ++l)
        if (!(light_energy[l] > 0) && !capture.IsTestLight(l))
            return absl::InvalidArgumentError(StrCat("/lights/", l, ": light '", capture.lights[l].id,
                                                     "' lights no hair in any image (all black in the masks)"));
    return Status();
}

StatusOr<capture::Capture> ValidateCapture(const std::filesystem::path& directory, CheckLevel level,
                                           capture::ManifestReport* report) {
    capture::ManifestReport local;
    capture::ManifestReport& r = report ? *report : local;
    const size_t before = r.issues.size();
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Capture cap, capture::LoadCapture(directory, {}, &r));
    if (level >= CheckLevel::kFiles) capture::CheckCaptureFiles(cap, r);
    if (level >= CheckLevel::kDeep && r.issues.size() == before) {
        Status deep = CheckDeep(cap);
        if (!deep.ok()) r.Add("", std::string(deep.message()));
    }
    if (r.issues.size() == before) return cap;
    capture::ManifestReport found;
    found.issues.assign(r.issues.begin() + long(before), r.issues.end());
    return found.ToStatus(StrCat("capture '", directory.string(), "'"));
}

}  // namespace groomlight::scene
