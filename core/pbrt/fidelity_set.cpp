#include "core/pbrt/fidelity_set.h"

#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/base/strings.h"
#include "core/capture/image_io.h"
#include "core/geometry/strand_io.h"
#include "core/metrics/metrics.h"

namespace groomlight::pbrt {
namespace {

using json = nlohmann::json;

// Reads a field, turning a missing key or a wrong type into an error that names it.
template <typename T>
StatusOr<T> Field(const json& j, const std::string& pointer) {
    try {
        return j.at(json::json_pointer(pointer)).get<T>();
    } catch (const json::exception& e) {
        return absl::InvalidArgumentError(StrCat("fidelity.json ", pointer, ": ", e.what()));
    }
}

StatusOr<capture::Camera> ParseCamera(const json& j, const std::string& pointer) {
    capture::Camera cam;
    GROOMLIGHT_ASSIGN_OR_RETURN(cam.id, Field<std::string>(j, pointer + "/id"));
    GROOMLIGHT_ASSIGN_OR_RETURN(cam.width, Field<int>(j, pointer + "/width"));
    GROOMLIGHT_ASSIGN_OR_RETURN(cam.height, Field<int>(j, pointer + "/height"));
    GROOMLIGHT_ASSIGN_OR_RETURN(auto K, (Field<std::vector<std::vector<double>>>(j, pointer + "/K")));
    GROOMLIGHT_ASSIGN_OR_RETURN(auto Rt, (Field<std::vector<std::vector<double>>>(j, pointer + "/world_to_camera")));
    if (K.size() != 3 || Rt.size() != 3)
        return absl::InvalidArgumentError(StrCat("fidelity.json ", pointer, ": K or world_to_camera is not 3 rows"));
    for (int r = 0; r < 3; ++r) {
        if (K[r].size() != 3 || Rt[r].size() != 4)
            return absl::InvalidArgumentError(
                StrCat("fidelity.json ", pointer, ": K must be 3x3, world_to_camera 3x4"));
        for (int c = 0; c < 3; ++c) cam.R[r][c] = Rt[r][c];
    }
    cam.t = Vec3d(Rt[0][3], Rt[1][3], Rt[2][3]);
    cam.fx = K[0][0];
    cam.fy = K[1][1];
    cam.cx = K[0][2];
    cam.cy = K[1][2];
    cam.skew = K[0][1];
    return cam;
}

StatusOr<capture::PointLight> ParseLight(const json& j, const std::string& pointer) {
    capture::PointLight light;
    GROOMLIGHT_ASSIGN_OR_RETURN(light.id, Field<std::string>(j, pointer + "/id"));
    GROOMLIGHT_ASSIGN_OR_RETURN(auto p, Field<std::vector<double>>(j, pointer + "/position"));
    GROOMLIGHT_ASSIGN_OR_RETURN(auto i, Field<std::vector<double>>(j, pointer + "/intensity"));
    if (p.size() != 3 || i.size() != 3)
        return absl::InvalidArgumentError(StrCat("fidelity.json ", pointer, ": position and intensity need 3 values"));
    light.position = Vec3d(p[0], p[1], p[2]);
    light.intensity = Vec3d(i[0], i[1], i[2]);
    return light;
}

StatusOr<render::HairMaterial> ParseMaterial(const json& j) {
    render::HairMaterial m;
    GROOMLIGHT_ASSIGN_OR_RETURN(auto sigma, Field<std::vector<float>>(j, "/material/sigma_a_rgb"));
    if (sigma.size() != 3) return absl::InvalidArgumentError("fidelity.json /material/sigma_a_rgb: need 3 values");
    m.sigma_a = Vec3f(sigma[0], sigma[1], sigma[2]);
    GROOMLIGHT_ASSIGN_OR_RETURN(m.beta_m, Field<float>(j, "/material/beta_m"));
    GROOMLIGHT_ASSIGN_OR_RETURN(m.beta_n, Field<float>(j, "/material/beta_n"));
    GROOMLIGHT_ASSIGN_OR_RETURN(m.alpha_degrees, Field<float>(j, "/material/alpha"));
    GROOMLIGHT_ASSIGN_OR_RETURN(m.eta, Field<float>(j, "/material/eta"));
    return m;
}

template <typename T>
StatusOr<size_t> IndexOf(const std::vector<T>& items, const std::string& id, const std::string& pointer) {
    for (size_t i = 0; i < items.size(); ++i)
        if (items[i].id == id) return i;
    return absl::InvalidArgumentError(StrCat("fidelity.json ", pointer, ": no \"", id, "\""));
}

StatusOr<FidelityFrame> ParseFrame(const json& j, const FidelitySet& set, const std::string& pointer) {
    FidelityFrame f;
    GROOMLIGHT_ASSIGN_OR_RETURN(f.id, Field<std::string>(j, pointer + "/id"));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string camera, Field<std::string>(j, pointer + "/camera"));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string light, Field<std::string>(j, pointer + "/light"));
    GROOMLIGHT_ASSIGN_OR_RETURN(f.camera, IndexOf(set.cameras, camera, pointer + "/camera"));
    GROOMLIGHT_ASSIGN_OR_RETURN(f.light, IndexOf(set.lights, light, pointer + "/light"));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string image, Field<std::string>(j, pointer + "/images/spp1024"));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string second, Field<std::string>(j, pointer + "/images/second_1024spp_estimate"));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string clean, Field<std::string>(j, pointer + "/images/spp2048"));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string mask, Field<std::string>(j, pointer + "/mask"));
    f.image = set.directory / image;
    f.second_image = set.directory / second;
    f.clean_image = set.directory / clean;
    f.mask = set.directory / mask;
    GROOMLIGHT_ASSIGN_OR_RETURN(f.ceiling_db,
                                Field<double>(j, pointer + "/ceilings/psnr_peak1_mask_two_disjoint_1024spp_renders"));
    f.pbrt_seconds = j.at(json::json_pointer(pointer + "/ceilings")).value("render_s_1024spp_single_thread", 0.0);
    return f;
}

StatusOr<json> ReadJson(const std::filesystem::path& file) {
    std::ifstream in(file);
    if (!in) return absl::NotFoundError(StrCat(file.string(), ": cannot open"));
    std::stringstream text;
    text << in.rdbuf();
    json j = json::parse(text.str(), nullptr, false);
    if (j.is_discarded()) return absl::InvalidArgumentError(StrCat(file.string(), ": not valid JSON"));
    return j;
}

Status ParseSet(const json& j, FidelitySet& set) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string format, Field<std::string>(j, "/format"));
    if (format != "pbrt_lite.fidelity/1")
        return absl::InvalidArgumentError(
            StrCat("fidelity.json /format: expected pbrt_lite.fidelity/1, found ", format));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string strands, Field<std::string>(j, "/hair/strands"));
    GROOMLIGHT_ASSIGN_OR_RETURN(double scale, Field<double>(j, "/hair/scale_to_meters"));
    GROOMLIGHT_ASSIGN_OR_RETURN(set.radius, Field<double>(j, "/hair/radius"));
    GROOMLIGHT_ASSIGN_OR_RETURN(set.strands, geometry::ReadStrandsInMeters(set.directory / strands, scale));
    GROOMLIGHT_ASSIGN_OR_RETURN(set.material, ParseMaterial(j));
    GROOMLIGHT_ASSIGN_OR_RETURN(set.max_depth, Field<int>(j, "/render/maxdepth"));
    for (size_t i = 0; i < j.value("cameras", json::array()).size(); ++i) {
        GROOMLIGHT_ASSIGN_OR_RETURN(capture::Camera cam, ParseCamera(j, StrCat("/cameras/", i)));
        set.cameras.push_back(cam);
    }
    for (size_t i = 0; i < j.value("lights", json::array()).size(); ++i) {
        GROOMLIGHT_ASSIGN_OR_RETURN(capture::PointLight light, ParseLight(j, StrCat("/lights/", i)));
        set.lights.push_back(light);
    }
    for (size_t i = 0; i < j.value("frames", json::array()).size(); ++i) {
        GROOMLIGHT_ASSIGN_OR_RETURN(FidelityFrame frame, ParseFrame(j, set, StrCat("/frames/", i)));
        set.frames.push_back(frame);
    }
    if (set.frames.empty()) return absl::InvalidArgumentError("fidelity.json /frames: no frames");
    return Status();
}

// Mean of the first three channels over the mask.
double MaskedMean(const capture::Image& image, const capture::Image& mask) {
    double sum = 0;
    size_t n = 0;
    for (int y = 0; y < image.height; ++y)
        for (int x = 0; x < image.width; ++x) {
            if (mask.at(x, y, 0) <= 0.5f) continue;
            for (int c = 0; c < 3; ++c) sum += image.at(x, y, c);
            n += 3;
        }
    return n ? sum / double(n) : 0;
}

}  // namespace

StatusOr<FidelitySet> LoadFidelitySet(const std::filesystem::path& dir) {
    FidelitySet set;
    set.directory = dir;
    GROOMLIGHT_ASSIGN_OR_RETURN(json j, ReadJson(dir / "fidelity.json"));
    GROOMLIGHT_RETURN_IF_ERROR(ParseSet(j, set));
    return set;
}

StatusOr<std::unique_ptr<render::HairScene>> BuildFidelityScene(const FidelitySet& set, render::CurveBasis basis) {
    render::SceneOptions options;
    options.basis = basis;
    options.default_radius = float(set.radius);
    return render::HairScene::Create(set.strands, nullptr, options);
}

StatusOr<FidelityScore> ScoreFidelityFrame(const FidelitySet& set, const render::HairScene& scene,
                                           const FidelityFrame& frame, render::RenderSettings settings) {
    settings.max_bounces = set.max_depth;
    render::Lighting lighting;
    lighting.point_lights = {set.lights[frame.light]};
    render::RenderStats stats;
    GROOMLIGHT_ASSIGN_OR_RETURN(
        capture::Image ours,
        render::RenderImage(scene, set.material, set.cameras[frame.camera], lighting, settings, &stats));
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image theirs, capture::ReadImage(frame.image));
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image clean, capture::ReadImage(frame.clean_image));
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image mask, capture::ReadMask(frame.mask));
    FidelityScore score;
    GROOMLIGHT_ASSIGN_OR_RETURN(metrics::MaskedError vs_1024, metrics::CompareMasked(ours, theirs, mask));
    GROOMLIGHT_ASSIGN_OR_RETURN(metrics::MaskedError vs_2048, metrics::CompareMasked(ours, clean, mask));
    score.psnr_db = vs_1024.psnr_db;
    score.clean_psnr_db = vs_2048.psnr_db;
    score.ceiling_db = frame.ceiling_db;
    double clean_mean = MaskedMean(clean, mask);
    score.brightness_ratio = clean_mean > 0 ? MaskedMean(ours, mask) / clean_mean : 0;
    score.seconds = stats.seconds;
    score.nonfinite_samples = stats.nonfinite_samples;
    return score;
}

}  // namespace groomlight::pbrt
