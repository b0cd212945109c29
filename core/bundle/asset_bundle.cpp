#include "core/bundle/asset_bundle.h"

#include <algorithm>
#include <cmath>
#include <functional>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/json_limits.h"
#include "core/base/strings.h"
#include "core/capture/image_io.h"

namespace groomlight::bundle {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using stage1::Stage1Params;
using stage1::VolumeSize;

// The sections this module owns; everything else in appearance.json is document_json.
constexpr const char* kOwnedKeys[] = {"format", "stage1", "residual"};

Status WriteText(const fs::path& path, const std::string& text) {
    return WriteFileBytesAtomically(path, text.data(), text.size());
}

StatusOr<json> ReadJsonFile(const fs::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    GROOMLIGHT_RETURN_IF_ERROR(
        CheckJsonNesting(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), path.string()));
    json j = json::parse(bytes.begin(), bytes.end(), nullptr, false);
    if (!j.is_object()) return absl::InvalidArgumentError(StrCat(path.string(), ": not a JSON object"));
    return j;
}

// ---- volumes ----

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
        return absl::InvalidArgumentError(StrCat(kDocumentFile, ": ", what, ": ", e.what()));
    }
    if (s.layers < 1 || s.height < 1 || s.width < 1 || s.texels() > (1u << 26))
        return absl::InvalidArgumentError(StrCat(kDocumentFile, ": ", what, ": bad volume size"));
    return s;
}

// Texels of a volume image into the raw parameters: log space for the absorption, the
// bounded rotation's inverse for the correctives.
Status ReadVolume(const fs::path& file, const VolumeSize& size, std::vector<double>& raw, size_t offset, bool log_space,
                  double bound) {
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Image im, capture::ReadImage(file));
    if (im.width != size.width || im.height != size.height * size.layers || im.channels < 3)
        return absl::InvalidArgumentError(StrCat(file.string(), ": expected ", size.width, "x",
                                                 size.height * size.layers, " RGB, found ", im.width, "x", im.height));
    for (size_t t = 0; t < size.texels(); ++t)
        for (size_t c = 0; c < 3; ++c) {
            double v = im.pixels[size_t(im.channels) * t + c];
            if (!std::isfinite(v)) return absl::InvalidArgumentError(StrCat(file.string(), ": non-finite texel ", t));
            raw[offset + 3 * t + c] = log_space ? std::log(std::max(v, 1e-12))
                                                : bound * std::atanh(std::clamp(v / bound, -0.999999, 0.999999));
        }
    return Status();
}

// ---- stage 1 ----

json Stage1Section(const Stage1Params& p, const std::vector<std::string>& light_ids) {
    json s = {
        {"bsdf", "chiang2016"},
        {"beta_m", p.beta_m()},
        {"beta_n", p.beta_n()},
        {"alpha_degrees", p.alpha_degrees()},
        {"eta", p.eta()},
        {"sigma_a", {{"file", kSigmaFile}, {"size", SizeJson(p.sigma_size())}, {"units", "per unit fibre radius"}}},
        {"rotation",
         {{"file", kRotationFile},
          {"size", SizeJson(p.rotation_size())},
          {"units", "Rodrigues vector, radians"},
          {"max_degrees", p.max_rotation_radians() * 180 / 3.14159265358979323846}}},
        {"lookup", "(u, v, w) of the scalp map; bilinear in (u, v), linear in w; texel centres at (i + 0.5) / n"}};
    json gains = json::array();
    for (size_t l = 0; l < p.num_lights(); ++l)
        gains.push_back({{"light", l < light_ids.size() ? light_ids[l] : StrCat(l)},
                         {"gain", {p.Gain(l, 0), p.Gain(l, 1), p.Gain(l, 2)}}});
    s["light_gains"] = gains;
    const Vec3d head = p.HeadAlbedo();
    s["head_albedo"] = {head.x, head.y, head.z};
    return s;
}

Status WriteStage1Volumes(const fs::path& dir, const Stage1Params& p) {
    GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(
        dir / kSigmaFile, VolumeImage(p.sigma_size(), [&](size_t t, int c) { return p.SigmaTexel(t, c); }), false));
    return capture::WriteExr(dir / kRotationFile,
                             VolumeImage(p.rotation_size(), [&](size_t t, int c) { return p.RotationTexel(t, c); }),
                             false);
}

Status ReadStage1(const fs::path& dir, const json& s1, AssetBundle& b) {
    GROOMLIGHT_ASSIGN_OR_RETURN(VolumeSize ss, SizeFrom(s1.at("sigma_a").at("size"), "/stage1/sigma_a/size"));
    GROOMLIGHT_ASSIGN_OR_RETURN(VolumeSize rs, SizeFrom(s1.at("rotation").at("size"), "/stage1/rotation/size"));
    const json& gains = s1.at("light_gains");
    double max_deg = s1.at("rotation").value("max_degrees", 10.0);
    b.stage1 = Stage1Params(ss, rs, gains.size(), max_deg);
    b.stage1.Initialise(s1.at("beta_m"), s1.at("beta_n"), s1.at("alpha_degrees"), s1.at("eta"), {1, 1, 1});
    std::vector<double>& raw = b.stage1.raw();
    GROOMLIGHT_RETURN_IF_ERROR(
        ReadVolume(dir / s1.at("sigma_a").value("file", kSigmaFile), ss, raw, b.stage1.sigma_offset(), true, 0));
    GROOMLIGHT_RETURN_IF_ERROR(ReadVolume(dir / s1.at("rotation").value("file", kRotationFile), rs, raw,
                                          b.stage1.rotation_offset(), false, b.stage1.max_rotation_radians()));
    for (size_t l = 0; l < gains.size(); ++l) {
        b.light_ids.push_back(gains[l].at("light"));
        for (size_t c = 0; c < 3; ++c)
            raw[b.stage1.gain_offset() + 3 * l + c] = std::log(double(gains[l].at("gain")[c]));
    }
    if (s1.contains("head_albedo")) {  // bundles before the head was fitted have none
        const json& h = s1.at("head_albedo");
        b.stage1.SetHeadAlbedo(Vec3d(h.at(0).get<double>(), h.at(1).get<double>(), h.at(2).get<double>()));
    }
    return Status();
}

// ---- stage 2 ----

StatusOr<Residual> ReadResidualSection(const fs::path& dir, const json& section) {
    const std::string where = (dir / kDocumentFile).string();
    if (!section.is_object()) return absl::InvalidArgumentError(StrCat(where, ": /residual must be an object"));
    Residual r;
    r.section_json = section.dump();
    r.whole_image = section.value("whole_image", false);
    if (section.value("dropped", false)) return r;
    std::string file = section.value("file", kResidualFile);
    if (file.find('/') != std::string::npos || file.find("..") != std::string::npos)
        return absl::InvalidArgumentError(StrCat(where, ": /residual/file must be a file name in the bundle"));
    GROOMLIGHT_ASSIGN_OR_RETURN(r.model, stage2::ReadResidual(dir / file));
    return r;
}

json ResidualSection(const Residual& r) {
    json s = json::parse(r.section_json, nullptr, false);
    if (!s.is_object()) s = json::object();
    if (r.dropped()) {
        s["dropped"] = true;
        s.erase("file");
    } else {
        s["file"] = kResidualFile;
        s.erase("dropped");
    }
    s["whole_image"] = r.whole_image;
    return s;
}

// ---- strand edits ----

constexpr const char* kStrandAbsorptionFormat = "groomlight.strand-absorption/1";

StatusOr<std::optional<StrandAbsorption>> ReadStrandAbsorption(const fs::path& dir) {
    const fs::path file = dir / kStrandAbsorptionFile;
    if (!fs::exists(file)) return std::optional<StrandAbsorption>();
    GROOMLIGHT_ASSIGN_OR_RETURN(json j, ReadJsonFile(file));
    if (j.value("format", "") != kStrandAbsorptionFormat)
        return absl::InvalidArgumentError(StrCat(file.string(), ": not a ", kStrandAbsorptionFormat, " file"));
    StrandAbsorption e;
    try {
        e.strands = j.at("strands");
        for (const json& row : j.at("sigma_a")) {
            uint32_t id = row.at(0);
            Vec3d s(row.at(1), row.at(2), row.at(3));
            if (id >= e.strands)
                return absl::InvalidArgumentError(StrCat(file.string(), ": strand ", id, " of ", e.strands));
            if (!(s.x > 0 && s.y > 0 && s.z > 0) || !std::isfinite(s.x + s.y + s.z))
                return absl::InvalidArgumentError(
                    StrCat(file.string(), ": strand ", id, ": sigma_a must be positive and finite"));
            e.sigma_a[id] = s;
        }
    } catch (const json::exception& ex) { return absl::InvalidArgumentError(StrCat(file.string(), ": ", ex.what())); }
    return std::optional<StrandAbsorption>(std::move(e));
}

std::string StrandAbsorptionText(const StrandAbsorption& e) {
    json rows = json::array();
    for (const auto& [id, s] : e.sigma_a) rows.push_back({id, s.x, s.y, s.z});
    json j = {{"format", kStrandAbsorptionFormat},
              {"strands", e.strands},
              {"units", "per unit fibre radius"},
              {"sigma_a", rows}};
    return j.dump(1);
}

}  // namespace

Status AssetBundle::Merge(std::string_view patch_json) {
    json patch = json::parse(patch_json.empty() ? std::string_view("{}") : patch_json, nullptr, false);
    if (!patch.is_object()) return absl::InvalidArgumentError("bundle: a document patch must be a JSON object");
    for (const char* key : kOwnedKeys)
        if (patch.contains(key))
            return absl::InvalidArgumentError(StrCat("bundle: /", key, " is written from the bundle's values"));
    json doc = json::parse(document_json, nullptr, false);
    if (!doc.is_object()) doc = json::object();
    doc.merge_patch(patch);
    document_json = doc.dump();
    return Status();
}

std::string AssetBundle::Field(const std::string& key) const {
    json doc = json::parse(document_json, nullptr, false);
    return doc.is_object() && doc.contains(key) ? doc[key].dump() : "null";
}

int BundleBounces(const AssetBundle& bundle, int fallback) {
    const json model = json::parse(bundle.Field("model"), nullptr, false);
    if (!model.is_object() || !model.contains("bounces") || !model["bounces"].is_number_integer()) return fallback;
    const int bounces = model["bounces"].get<int>();
    return bounces >= 1 ? bounces : fallback;
}

AssetBundle Stage1Bundle(const stage1::Stage1Params& params, const capture::Capture& capture) {
    AssetBundle b;
    b.stage1 = params;
    for (const capture::PointLight& l : capture.lights) b.light_ids.push_back(l.id);
    return b;
}

StatusOr<AssetBundle> ReadBundle(const fs::path& dir) {
    const fs::path file = dir / kDocumentFile;
    GROOMLIGHT_ASSIGN_OR_RETURN(json doc, ReadJsonFile(file));
    if (doc.value("format", "") != kFormat)
        return absl::InvalidArgumentError(StrCat(file.string(), ": not a ", kFormat, " document"));
    if (!doc.contains("stage1")) return absl::InvalidArgumentError(StrCat(file.string(), ": no /stage1 section"));
    AssetBundle b;
    try {
        GROOMLIGHT_RETURN_IF_ERROR(ReadStage1(dir, doc["stage1"], b));
    } catch (const json::exception& e) {
        return absl::InvalidArgumentError(StrCat(file.string(), ": /stage1: ", e.what()));
    }
    if (doc.contains("residual")) {
        GROOMLIGHT_ASSIGN_OR_RETURN(b.residual, ReadResidualSection(dir, doc["residual"]));
    }
    GROOMLIGHT_ASSIGN_OR_RETURN(b.strand_absorption, ReadStrandAbsorption(dir));
    for (const char* key : kOwnedKeys) doc.erase(key);
    b.document_json = doc.dump();
    return b;
}

Status WriteBundle(const fs::path& dir, const AssetBundle& b) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) return absl::PermissionDeniedError(StrCat("cannot create '", dir.string(), "': ", ec.message()));
    json doc = json::parse(b.document_json, nullptr, false);
    if (!doc.is_object()) return absl::InvalidArgumentError("bundle: document_json is not a JSON object");
    doc["format"] = kFormat;
    doc["stage1"] = Stage1Section(b.stage1, b.light_ids);
    GROOMLIGHT_RETURN_IF_ERROR(WriteStage1Volumes(dir, b.stage1));
    if (b.residual) doc["residual"] = ResidualSection(*b.residual);
    if (b.residual && b.residual->model) {
        GROOMLIGHT_RETURN_IF_ERROR(stage2::WriteResidual(dir / kResidualFile, *b.residual->model));
    } else {
        fs::remove(dir / kResidualFile, ec);
    }
    if (b.strand_absorption) {
        GROOMLIGHT_RETURN_IF_ERROR(WriteText(dir / kStrandAbsorptionFile, StrandAbsorptionText(*b.strand_absorption)));
    } else {
        fs::remove(dir / kStrandAbsorptionFile, ec);
    }
    return WriteText(dir / kDocumentFile, doc.dump(2));
}

std::vector<std::string> BundleFiles(const fs::path& dir) {
    std::vector<std::string> out;
    for (const char* name : {kDocumentFile, kSigmaFile, kRotationFile, kResidualFile, kStrandAbsorptionFile})
        if (fs::is_regular_file(dir / name)) out.push_back(name);
    return out;
}

}  // namespace groomlight::bundle
