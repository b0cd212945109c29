#include "core/stage1/appearance_assets.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/strings.h"
#include "core/capture/image_io.h"

namespace groomlight::stage1 {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

capture::Image VolumeImage(const VolumeSize& size, const std::function<double(size_t, int)>& value) {
    capture::Image im(size.width, size.height * size.layers, 3);
    for (size_t t = 0; t < size.texels(); ++t)
        for (int c = 0; c < 3; ++c) im.pixels[3 * t + size_t(c)] = float(value(t, c));
    return im;
}

json SizeJson(const VolumeSize& s) { return {{"layers", s.layers}, {"height", s.height}, {"width", s.width}}; }

StatusOr<VolumeSize> SizeFrom(const json& j, const std::string& what) {
    VolumeSize s;
    try {
        s.layers = j.at("layers");
        s.height = j.at("height");
        s.width = j.at("width");
    } catch (const json::exception& e) {
        return absl::InvalidArgumentError(StrCat("appearance.json: ", what, ": ", e.what()));
    }
    if (s.layers < 1 || s.height < 1 || s.width < 1 || s.texels() > (1u << 26))
        return absl::InvalidArgumentError(StrCat("appearance.json: ", what, ": bad volume size"));
    return s;
}

}  // namespace

Status WriteStage1Assets(const fs::path& dir, const Stage1Params& p, const std::vector<std::string>& light_ids,
                         const std::string& extra_json) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) return absl::PermissionDeniedError(StrCat("cannot create '", dir.string(), "': ", ec.message()));
    json doc = json::object();
    if (fs::exists(dir / "appearance.json")) {  // keep fields written by others (forward compatible)
        auto bytes = ReadFileBytes(dir / "appearance.json");
        if (bytes.ok()) {
            json old = json::parse(bytes->begin(), bytes->end(), nullptr, false);
            if (old.is_object()) doc = old;
        }
    }
    doc["format"] = kAppearanceFormat;
    doc["stage1"] = {
        {"bsdf", "chiang2016"},
        {"beta_m", p.beta_m()}, {"beta_n", p.beta_n()}, {"alpha_degrees", p.alpha_degrees()}, {"eta", p.eta()},
        {"sigma_a", {{"file", "sigma_a.exr"}, {"size", SizeJson(p.sigma_size())}, {"units", "per unit fibre radius"}}},
        {"rotation", {{"file", "rotation.exr"}, {"size", SizeJson(p.rotation_size())}, {"units", "Rodrigues vector, radians"},
                      {"max_degrees", p.max_rotation_radians() * 180 / 3.14159265358979323846}}},
        {"lookup", "(u, v, w) of the scalp map; bilinear in (u, v), linear in w; texel centres at (i + 0.5) / n"}};
    json gains = json::array();
    for (size_t l = 0; l < p.num_lights(); ++l)
        gains.push_back({{"light", l < light_ids.size() ? light_ids[l] : StrCat(l)},
                         {"gain", {p.Gain(l, 0), p.Gain(l, 1), p.Gain(l, 2)}}});
    doc["stage1"]["light_gains"] = gains;
    json extra = json::parse(extra_json.empty() ? "{}" : extra_json, nullptr, false);
    if (extra.is_object()) doc.merge_patch(extra);
    GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(
        dir / "sigma_a.exr", VolumeImage(p.sigma_size(), [&](size_t t, int c) { return p.SigmaTexel(t, c); }), false));
    GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(
        dir / "rotation.exr", VolumeImage(p.rotation_size(), [&](size_t t, int c) { return p.RotationTexel(t, c); }), false));
    std::string text = doc.dump(2);
    return WriteFileBytesAtomically(dir / "appearance.json", text.data(), text.size());
}

StatusOr<Stage1Assets> ReadStage1Assets(const fs::path& dir) {
    fs::path file = dir / "appearance.json";
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(file));
    json doc = json::parse(bytes.begin(), bytes.end(), nullptr, false);
    if (doc.is_discarded() || doc.value("format", "") != kAppearanceFormat)
        return absl::InvalidArgumentError(StrCat(file.string(), ": not a ", kAppearanceFormat, " document"));
    if (!doc.contains("stage1")) return absl::InvalidArgumentError(StrCat(file.string(), ": no /stage1 section"));
    const json& s1 = doc["stage1"];
    Stage1Assets a;
    try {
        GROOMLIGHT_ASSIGN_OR_RETURN(VolumeSize ss, SizeFrom(s1.at("sigma_a").at("size"), "/stage1/sigma_a/size"));
        GROOMLIGHT_ASSIGN_OR_RETURN(VolumeSize rs, SizeFrom(s1.at("rotation").at("size"), "/stage1/rotation/size"));
        const json& gains = s1.at("light_gains");
        double max_deg = s1.at("rotation").value("max_degrees", 10.0);
        a.params = Stage1Params(ss, rs, gains.size(), max_deg);
        a.params.Initialise(s1.at("beta_m"), s1.at("beta_n"), s1.at("alpha_degrees"), s1.at("eta"), {1, 1, 1});
        std::vector<double>& raw = a.params.raw();
        auto read_volume = [&](const std::string& name, const VolumeSize& size, size_t offset, bool log_space,
                               double bound) -> Status {
            GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image im, capture::ReadImage(dir / name));
            if (im.width != size.width || im.height != size.height * size.layers || im.channels < 3)
                return absl::InvalidArgumentError(StrCat((dir / name).string(), ": expected ", size.width, "x",
                                                         size.height * size.layers, " RGB, found ", im.width, "x", im.height));
            for (size_t t = 0; t < size.texels(); ++t)
                for (size_t c = 0; c < 3; ++c) {
                    double v = im.pixels[size_t(im.channels) * t + c];
                    if (!std::isfinite(v)) return absl::InvalidArgumentError(StrCat((dir / name).string(), ": non-finite texel ", t));
                    raw[offset + 3 * t + c] = log_space ? std::log(std::max(v, 1e-12))
                                                        : bound * std::atanh(std::clamp(v / bound, -0.999999, 0.999999));
                }
            return Status();
        };
        GROOMLIGHT_RETURN_IF_ERROR(read_volume(s1.at("sigma_a").value("file", "sigma_a.exr"), ss, a.params.sigma_offset(), true, 0));
        GROOMLIGHT_RETURN_IF_ERROR(read_volume(s1.at("rotation").value("file", "rotation.exr"), rs, a.params.rotation_offset(),
                                               false, a.params.max_rotation_radians()));
        for (size_t l = 0; l < gains.size(); ++l) {
            a.light_ids.push_back(gains[l].at("light"));
            for (size_t c = 0; c < 3; ++c) raw[a.params.gain_offset() + 3 * l + c] = std::log(double(gains[l].at("gain")[c]));
        }
    } catch (const json::exception& e) {
        return absl::InvalidArgumentError(StrCat(file.string(), ": ", e.what()));
    }
    a.json = doc.dump();
    return a;
}

}  // namespace groomlight::stage1
