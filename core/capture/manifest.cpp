#include "core/capture/manifest.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/json_limits.h"
#include "core/base/strings.h"
#include "core/capture/image_io.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/strand_io.h"

namespace groomlight::capture {
namespace {

using json = nlohmann::json;

std::string Child(const std::string& pointer, const std::string& key) {
    std::string escaped;
    for (char c : key) {
        if (c == '~') escaped += "~0";
        else if (c == '/') escaped += "~1";
        else escaped += c;
    }
    return pointer + "/" + escaped;
}
// Python's json module writes NaN, Infinity and -Infinity as bare tokens, which JSON forbids.
// Turn them into marker strings so that validation can name the field that holds one.
constexpr std::string_view kNonFiniteMarker = "\x01groomlight-non-finite:";

std::string MarkNonFiniteTokens(const std::string& text) {
    std::string out;
    out.reserve(text.size());
    bool in_string = false;
    for (size_t i = 0; i < text.size(); ++i) {
        char c = text[i];
        if (in_string) {
            out += c;
            if (c == '\\' && i + 1 < text.size()) out += text[++i];
            else if (c == '"') in_string = false;
            continue;
        }
        if (c == '"') {
            in_string = true;
            out += c;
            continue;
        }
        bool matched = false;
        for (std::string_view token : {"-Infinity", "Infinity", "NaN"}) {
            if (text.compare(i, token.size(), token) == 0) {
                out += "\"\\u0001groomlight-non-finite:";
                out += token;
                out += '"';
                i += token.size() - 1;
                matched = true;
                break;
            }
        }
        if (!matched) out += c;
    }
    return out;
}

std::string Child(const std::string& pointer, size_t index) { return pointer + "/" + std::to_string(index); }

// Walks one JSON object, recording type errors and unknown keys against its pointer.
class ObjectChecker {
public:
    ObjectChecker(const json& object, std::string pointer, ManifestReport& report)
        : object_(object), pointer_(std::move(pointer)), report_(report) {
        ok_ = object_.is_object();
        if (!ok_) report_.Add(pointer_, "expected an object");
    }
    bool ok() const { return ok_; }
    const std::string& pointer() const { return pointer_; }

    const json* Get(const std::string& key, bool required) {
        known_.insert(key);
        if (!ok_) return nullptr;
        auto it = object_.find(key);
        if (it == object_.end()) {
            if (required) report_.Add(Child(pointer_, key), "required field is missing");
            return nullptr;
        }
        return &*it;
    }

    std::optional<std::string> String(const std::string& key, bool required) {
        const json* v = Get(key, required);
        if (!v) return std::nullopt;
        if (!v->is_string()) {
            report_.Add(Child(pointer_, key), "expected a string");
            return std::nullopt;
        }
        return v->get<std::string>();
    }

    std::optional<double> Number(const std::string& key, bool required) {
        const json* v = Get(key, required);
        if (!v) return std::nullopt;
        return NumberAt(*v, Child(pointer_, key));
    }

    std::optional<double> NumberAt(const json& v, const std::string& ptr) {
        if (v.is_string() && v.get<std::string>().rfind(kNonFiniteMarker, 0) == 0) {
            report_.Add(
                ptr, StrCat("expected a finite number, found ", v.get<std::string>().substr(kNonFiniteMarker.size())));
            return std::nullopt;
        }
        if (!v.is_number()) {
            report_.Add(ptr, "expected a number");
            return std::nullopt;
        }
        double d = v.get<double>();
        if (!std::isfinite(d)) {
            report_.Add(ptr, "expected a finite number (NaN or Inf given)");
            return std::nullopt;
        }
        return d;
    }

    // A fixed-shape matrix of finite numbers (rows x cols; rows == 0 means a flat vector).
    std::optional<std::vector<double>> Matrix(const std::string& key, size_t rows, size_t cols, bool required) {
        const json* v = Get(key, required);
        if (!v) return std::nullopt;
        std::string ptr = Child(pointer_, key);
        std::string shape = rows ? StrCat(rows, "x", cols, " matrix (array of ", rows, " arrays of ", cols, " numbers)")
                                 : StrCat("array of ", cols, " numbers");
        std::vector<double> out;
        bool good = true;
        auto take_row = [&](const json& row, const std::string& row_ptr) {
            if (!row.is_array() || row.size() != cols) {
                report_.Add(row_ptr, StrCat("wrong shape: expected a ", shape));
                good = false;
                return;
            }
            for (size_t c = 0; c < cols; ++c) {
                auto d = NumberAt(row[c], Child(row_ptr, c));
                if (!d) good = false;
                else out.push_back(*d);
            }
        };
        if (rows == 0) {
            take_row(*v, ptr);
        } else if (!v->is_array() || v->size() != rows) {
            report_.Add(ptr, StrCat("wrong shape: expected a ", shape));
            return std::nullopt;
        } else {
            for (size_t r = 0; r < rows; ++r) take_row((*v)[r], Child(ptr, r));
        }
        if (!good) return std::nullopt;
        return out;
    }

    void RejectUnknownKeys() {
        if (!ok_) return;
        for (auto it = object_.begin(); it != object_.end(); ++it) {
            if (!known_.count(it.key()) && it.key() != "extra") {
                report_.Add(Child(pointer_, it.key()), "unknown key (put custom data under \"extra\")");
            }
        }
    }

private:
    const json& object_;
    std::string pointer_;
    ManifestReport& report_;
    std::set<std::string> known_;
    bool ok_ = true;
};

void CheckFile(const Capture& capture, const std::string& relative, const std::string& pointer,
               const ManifestOptions& options, ManifestReport& report) {
    if (relative.empty()) {
        report.Add(pointer, "empty path");
        return;
    }
    std::filesystem::path p(relative);
    if (p.is_absolute()) {
        report.Add(pointer, "path must be relative to the capture directory");
        return;
    }
    for (const auto& part : p) {
        if (part == "..") {
            report.Add(pointer, "path must not leave the capture directory ('..')");
            return;
        }
    }
    std::error_code ec;
    if (!options.check_files_exist) return;
    if (!std::filesystem::is_regular_file(capture.Resolve(relative), ec)) {
        report.Add(pointer, StrCat("file not found: '", relative, "'"));
        return;
    }
    // A symbolic link may point anywhere: what it resolves to must still be inside the capture.
    if (!PathIsInside(capture.directory, capture.Resolve(relative)))
        report.Add(pointer, StrCat("'", relative, "' resolves outside the capture directory (a symbolic link?)"));
}

// An id array (splits) whose entries must name known ids.
std::vector<std::string> IdList(ObjectChecker& obj, const std::string& key, const std::map<std::string, size_t>& known,
                                const char* what, ManifestReport& report) {
    std::vector<std::string> out;
    const json* v = obj.Get(key, false);
    if (!v) return out;
    std::string ptr = Child(obj.pointer(), key);
    if (!v->is_array()) {
        report.Add(ptr, "expected an array of ids");
        return out;
    }
    for (size_t i = 0; i < v->size(); ++i) {
        const json& e = (*v)[i];
        if (!e.is_string()) {
            report.Add(Child(ptr, i), "expected a string id");
            continue;
        }
        std::string id = e.get<std::string>();
        if (!known.count(id)) report.Add(Child(ptr, i), StrCat("unknown ", what, " id '", id, "'"));
        else out.push_back(id);
    }
    return out;
}

}  // namespace

bool Capture::IsTestCamera(size_t camera) const {
    for (const auto& id : splits.test_cameras)
        if (cameras[camera].id == id) return true;
    return false;
}

bool Capture::IsTestLight(size_t light) const {
    for (const auto& id : splits.test_lights)
        if (lights[light].id == id) return true;
    return false;
}

Status ManifestReport::ToStatus(const std::string& context) const {
    if (issues.empty()) return Status();
    std::string message = StrCat(context, ": ", issues.size(), " problem", issues.size() == 1 ? "" : "s");
    for (const auto& issue : issues) message += "\n  " + issue.ToString();
    return absl::InvalidArgumentError(message);
}

namespace {

using IdMap = std::map<std::string, size_t>;

// The 3x3 part of world_to_camera must be a rotation: orthonormal rows and determinant +1.
void CheckRotation(const Camera& c, const std::string& pointer, ManifestReport& report) {
    double worst = 0;
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
            double d = c.R[a][0] * c.R[b][0] + c.R[a][1] * c.R[b][1] + c.R[a][2] * c.R[b][2];
            worst = std::max(worst, std::abs(d - (a == b ? 1.0 : 0.0)));
        }
    double det = c.R[0][0] * (c.R[1][1] * c.R[2][2] - c.R[1][2] * c.R[2][1]) -
        c.R[0][1] * (c.R[1][0] * c.R[2][2] - c.R[1][2] * c.R[2][0]) +
        c.R[0][2] * (c.R[1][0] * c.R[2][1] - c.R[1][1] * c.R[2][0]);
    if (worst > 1e-4 || det < 0)
        report.Add(Child(pointer, "world_to_camera"),
                   StrCat("the 3x3 part is not a rotation (orthonormality error ", worst, ", det ", det, ")"));
}

Camera ParseCamera(ObjectChecker& cam, size_t index, IdMap& ids, ManifestReport& report) {
    Camera c;
    auto id = cam.String("id", true);
    auto width = cam.Number("width", true), height = cam.Number("height", true);
    auto K = cam.Matrix("K", 3, 3, true);
    auto Rt = cam.Matrix("world_to_camera", 3, 4, true);
    if (id) {
        if (ids.count(*id)) report.Add(Child(cam.pointer(), "id"), StrCat("duplicate camera id '", *id, "'"));
        ids.emplace(*id, index);
        c.id = *id;
    }
    for (auto [value, key] : {std::pair{width, "width"}, std::pair{height, "height"}}) {
        if (value && (*value < 1 || *value > kMaxImageSide || *value != std::floor(*value)))
            report.Add(Child(cam.pointer(), key), StrCat("expected an integer in 1..", kMaxImageSide));
    }
    if (width && height && *width * *height > double(kMaxImagePixels))
        report.Add(Child(cam.pointer(), "width"),
                   StrCat(*width, "x", *height, " is over the limit of ", kMaxImagePixels, " pixels"));
    if (width) c.width = int(*width);
    if (height) c.height = int(*height);
    if (K) {
        const auto& k = *K;
        if (k[3] != 0 || k[6] != 0 || k[7] != 0 || k[8] != 1)
            report.Add(Child(cam.pointer(), "K"), "last row must be [0, 0, 1] and K[1][0] must be 0");
        if (!(k[0] > 0) || !(k[4] > 0))
            report.Add(Child(cam.pointer(), "K"), "focal lengths K[0][0] and K[1][1] must be positive");
        c.fx = k[0];
        c.skew = k[1];
        c.cx = k[2];
        c.fy = k[4];
        c.cy = k[5];
    }
    if (Rt) {
        const auto& m = *Rt;
        for (int r = 0; r < 3; ++r)
            for (int col = 0; col < 3; ++col) c.R[r][col] = m[r * 4 + col];
        c.t = Vec3d(m[3], m[7], m[11]);
        CheckRotation(c, cam.pointer(), report);
    }
    if (const json* dist = cam.Get("distortion", false)) {
        std::string ptr = Child(cam.pointer(), "distortion");
        if (!dist->is_array() || (dist->size() != 4 && dist->size() != 5)) {
            report.Add(ptr, "wrong shape: expected [k1, k2, p1, p2] or [k1, k2, p1, p2, k3]");
        } else {
            for (size_t d = 0; d < dist->size(); ++d)
                if (auto v = cam.NumberAt((*dist)[d], Child(ptr, d))) c.distortion[d] = *v;
        }
    }
    cam.RejectUnknownKeys();
    return c;
}

PointLight ParseLight(ObjectChecker& l, size_t index, IdMap& ids, ManifestReport& report) {
    PointLight light;
    if (auto id = l.String("id", true)) {
        if (ids.count(*id)) report.Add(Child(l.pointer(), "id"), StrCat("duplicate light id '", *id, "'"));
        ids.emplace(*id, index);
        light.id = *id;
    }
    if (auto type = l.String("type", false); type && *type != "point")
        report.Add(Child(l.pointer(), "type"), StrCat("unsupported light type '", *type, "' (only \"point\")"));
    if (auto p = l.Matrix("position", 0, 3, true)) light.position = Vec3d((*p)[0], (*p)[1], (*p)[2]);
    if (auto e = l.Matrix("intensity", 0, 3, true)) {
        light.intensity = Vec3d((*e)[0], (*e)[1], (*e)[2]);
        if ((*e)[0] < 0 || (*e)[1] < 0 || (*e)[2] < 0)
            report.Add(Child(l.pointer(), "intensity"), "must be non-negative");
    }
    l.RejectUnknownKeys();
    return light;
}

// Resolves an id field against `ids`; false (reported) when missing or unknown.
bool ResolveId(ObjectChecker& f, const char* key, const IdMap& ids, size_t& out, ManifestReport& report) {
    auto id = f.String(key, true);
    if (!id) return false;
    auto it = ids.find(*id);
    if (it == ids.end()) {
        report.Add(Child(f.pointer(), key), StrCat("unknown ", key, " id '", *id, "'"));
        return false;
    }
    out = it->second;
    return true;
}

// A frame; `pairs` catches a second frame of one camera and light.
Frame ParseFrame(ObjectChecker& f, const json& fj, const IdMap& camera_ids, const IdMap& light_ids,
                 std::set<std::pair<size_t, size_t>>& pairs, Capture& capture, const ManifestOptions& options,
                 ManifestReport& report) {
    Frame frame;
    bool refs_ok = ResolveId(f, "camera", camera_ids, frame.camera, report);
    refs_ok = ResolveId(f, "light", light_ids, frame.light, report) && refs_ok;
    if (refs_ok && !pairs.insert({frame.camera, frame.light}).second)
        report.Add(f.pointer(), "duplicate frame: this camera and light already have a frame");
    if (auto image = f.String("image", true)) {
        frame.image = *image;
        CheckFile(capture, *image, Child(f.pointer(), "image"), options, report);
    }
    if (auto mask = f.String("mask", false)) {
        frame.mask = *mask;
        CheckFile(capture, *mask, Child(f.pointer(), "mask"), options, report);
    }
    if (auto exposure = f.Number("exposure", false)) {
        if (!(*exposure > 0)) report.Add(Child(f.pointer(), "exposure"), "must be positive");
        frame.exposure = *exposure;
    }
    f.RejectUnknownKeys();
    if (auto e = fj.find("extra"); e != fj.end() && e->is_object()) {
        if (auto b = e->find("back_lit"); b != e->end()) {
            if (b->is_boolean()) frame.back_lit = b->get<bool>();
            else report.Add(Child(Child(f.pointer(), "extra"), "back_lit"), "expected true or false");
        }
    }
    return frame;
}

// Each element of the array at `key` through `parse`, which gets its checker and index.
template <typename Parse>
void ForEachObject(ObjectChecker& root, const char* key, ManifestReport& report, Parse parse) {
    const json* array = root.Get(key, true);
    if (!array) return;
    const std::string pointer = Child("", key);
    if (!array->is_array() || array->empty()) {
        report.Add(pointer, "expected a non-empty array");
        return;
    }
    for (size_t i = 0; i < array->size(); ++i) {
        ObjectChecker item((*array)[i], Child(pointer, i), report);
        if (item.ok()) parse(item, (*array)[i], i);
    }
}

void ParseHair(ObjectChecker& root, Capture& capture, const ManifestOptions& options, ManifestReport& report) {
    const json* hair = root.Get("hair", true);
    if (!hair) return;
    ObjectChecker h(*hair, "/hair", report);
    if (!h.ok()) return;
    if (auto strands = h.String("strands", true)) {
        capture.hair.strands = *strands;
        CheckFile(capture, *strands, "/hair/strands", options, report);
        if (!geometry::StrandFormatFromPath(*strands).ok())
            report.Add("/hair/strands", "unsupported strand format (expected .hair, .data, .tfx or .ply)");
    }
    if (auto s = h.Number("scale_to_meters", false)) {
        if (!(*s > 0)) report.Add("/hair/scale_to_meters", "must be positive");
        capture.hair.scale_to_meters = *s;
    }
    if (auto r = h.Number("radius", false)) {
        if (!(*r > 0) || *r > 0.01) report.Add("/hair/radius", "must be in (0, 0.01] metres");
        capture.hair.radius = *r;
    }
    if (auto basis = h.String("curve_basis", false)) {
        if (*basis != "linear" && *basis != "bspline" && *basis != "catmull_rom")
            report.Add("/hair/curve_basis", "must be linear, bspline or catmull_rom");
        capture.hair.curve_basis = *basis;
    }
    h.RejectUnknownKeys();
}

void ParseHead(ObjectChecker& root, Capture& capture, const ManifestOptions& options, ManifestReport& report) {
    const json* head = root.Get("head", false);
    if (!head) return;
    ObjectChecker h(*head, "/head", report);
    if (!h.ok()) return;
    HeadReference ref;
    if (auto mesh = h.String("mesh", true)) {
        ref.mesh = *mesh;
        CheckFile(capture, *mesh, "/head/mesh", options, report);
    }
    if (auto s = h.Number("scale_to_meters", false)) {
        if (!(*s > 0)) report.Add("/head/scale_to_meters", "must be positive");
        ref.scale_to_meters = *s;
    }
    if (auto a = h.Matrix("albedo", 0, 3, false)) {
        if (std::any_of(a->begin(), a->end(), [](double v) { return !(v >= 0 && v <= 1); }))
            report.Add("/head/albedo", "each value must be in [0, 1] (a linear Lambertian albedo)");
        ref.albedo = Vec3d((*a)[0], (*a)[1], (*a)[2]);
    }
    if (auto t = h.String("albedo_texture", false)) {
        ref.albedo_texture = *t;
        CheckFile(capture, *t, "/head/albedo_texture", options, report);
        if (ref.albedo) report.Add("/head/albedo_texture", "state albedo or albedo_texture, not both");
    }
    h.RejectUnknownKeys();
    capture.head = ref;
}

}  // namespace

std::optional<Capture> ParseCaptureManifest(const std::string& text, const std::filesystem::path& directory,
                                            const ManifestOptions& options, ManifestReport& report) {
    json doc;
    if (Status nesting = CheckJsonNesting(text, "capture.json"); !nesting.ok()) {
        report.Add("", std::string(nesting.message()));
        return std::nullopt;
    }
    try {
        doc = json::parse(MarkNonFiniteTokens(text));
    } catch (const json::exception& e) {
        report.Add("", StrCat("not valid JSON: ", e.what()));
        return std::nullopt;
    }
    Capture capture;
    capture.directory = directory;
    ObjectChecker root(doc, "", report);
    if (!root.ok()) return std::nullopt;
    if (auto format = root.String("format", true); format && *format != kCaptureFormat)
        report.Add("/format", StrCat("expected \"", kCaptureFormat, "\", found \"", *format, "\""));
    if (auto units = root.String("units", false); units && *units != "meters")
        report.Add("/units", "only \"meters\" is supported");

    IdMap camera_ids, light_ids;
    ForEachObject(root, "cameras", report, [&](ObjectChecker& c, const json&, size_t i) {
        capture.cameras.push_back(ParseCamera(c, i, camera_ids, report));
    });
    ForEachObject(root, "lights", report, [&](ObjectChecker& l, const json&, size_t i) {
        capture.lights.push_back(ParseLight(l, i, light_ids, report));
    });
    std::set<std::pair<size_t, size_t>> pairs;
    ForEachObject(root, "frames", report, [&](ObjectChecker& f, const json& fj, size_t) {
        capture.frames.push_back(ParseFrame(f, fj, camera_ids, light_ids, pairs, capture, options, report));
    });
    ParseHair(root, capture, options, report);
    ParseHead(root, capture, options, report);
    if (const json* splits = root.Get("splits", false)) {
        ObjectChecker s(*splits, "/splits", report);
        if (s.ok()) {
            capture.splits.test_cameras = IdList(s, "test_cameras", camera_ids, "camera", report);
            capture.splits.test_lights = IdList(s, "test_lights", light_ids, "light", report);
            s.RejectUnknownKeys();
        }
    }
    if (const json* extra = root.Get("extra", false)) capture.extra_json = extra->dump();
    root.RejectUnknownKeys();
    if (!report.ok()) return std::nullopt;
    return capture;
}

StatusOr<Capture> LoadCapture(const std::filesystem::path& directory, const ManifestOptions& options,
                              ManifestReport* report_out) {
    std::filesystem::path manifest = directory / "capture.json";
    auto bytes = ReadFileBytes(manifest);
    if (!bytes.ok()) {
        return Status(
            bytes.status().code(),
            StrCat("capture '", directory.string(), "': no readable capture.json (", bytes.status().message(), ")"));
    }
    ManifestReport local;
    ManifestReport& report = report_out ? *report_out : local;
    auto capture = ParseCaptureManifest(std::string(bytes->begin(), bytes->end()), directory, options, report);
    if (!capture) return report.ToStatus(StrCat("capture '", directory.string(), "'"));
    return std::move(*capture);
}

std::string CaptureManifestToJson(const Capture& c) {
    json doc;
    doc["format"] = kCaptureFormat;
    doc["units"] = c.units;
    json cams = json::array();
    for (const Camera& cam : c.cameras) {
        json j;
        j["id"] = cam.id;
        j["width"] = cam.width;
        j["height"] = cam.height;
        j["K"] = {{cam.fx, cam.skew, cam.cx}, {0.0, cam.fy, cam.cy}, {0.0, 0.0, 1.0}};
        json rt = json::array();
        for (int r = 0; r < 3; ++r) rt.push_back({cam.R[r][0], cam.R[r][1], cam.R[r][2], cam.t[size_t(r)]});
        j["world_to_camera"] = rt;
        if (cam.has_distortion()) j["distortion"] = cam.distortion;
        cams.push_back(j);
    }
    doc["cameras"] = cams;
    json lights = json::array();
    for (const PointLight& l : c.lights) {
        lights.push_back({{"id", l.id},
                          {"type", "point"},
                          {"position", {l.position.x, l.position.y, l.position.z}},
                          {"intensity", {l.intensity.x, l.intensity.y, l.intensity.z}}});
    }
    doc["lights"] = lights;
    json frames = json::array();
    for (const Frame& f : c.frames) {
        json j = {{"camera", c.cameras[f.camera].id},
                  {"light", c.lights[f.light].id},
                  {"image", f.image},
                  {"exposure", f.exposure}};
        if (!f.mask.empty()) j["mask"] = f.mask;
        if (f.back_lit) j["extra"] = {{"back_lit", true}};
        frames.push_back(j);
    }
    doc["frames"] = frames;
    doc["hair"] = {{"strands", c.hair.strands},
                   {"scale_to_meters", c.hair.scale_to_meters},
                   {"radius", c.hair.radius},
                   {"curve_basis", c.hair.curve_basis}};
    if (c.head) {
        doc["head"] = {{"mesh", c.head->mesh}, {"scale_to_meters", c.head->scale_to_meters}};
        if (c.head->albedo) doc["head"]["albedo"] = {c.head->albedo->x, c.head->albedo->y, c.head->albedo->z};
        if (!c.head->albedo_texture.empty()) doc["head"]["albedo_texture"] = c.head->albedo_texture;
    }
    doc["splits"] = {{"test_cameras", c.splits.test_cameras}, {"test_lights", c.splits.test_lights}};
    if (!c.extra_json.empty()) doc["extra"] = json::parse(c.extra_json, nullptr, false);
    return doc.dump(1);
}

Status WriteCaptureManifest(const Capture& capture) {
    std::string text = CaptureManifestToJson(capture);
    return WriteFileBytesAtomically(capture.directory / "capture.json", text.data(), text.size());
}

namespace {

// What is wrong with an image or mask of this shape for `cam` ("" when nothing): fits and renders
// index pixels by the camera's size and read three colour channels.
std::string ShapeProblem(const Camera& cam, std::string_view kind, int width, int height, int channels) {
    if (width != cam.width || height != cam.height)
        return StrCat(kind, " is ", width, "x", height, " but camera '", cam.id, "' is ", cam.width, "x", cam.height);
    if (kind == "image" && channels != 3 && channels != 4)
        return StrCat("image has ", channels, " channels; expected 3 (RGB) or 4 (RGBA)");
    return "";
}

// The mask's problem for frame `i`, read once per distinct mask file.
void CheckFrameMask(const Capture& capture, size_t i, std::map<std::string, ImageInfo>& cache, ManifestReport& report) {
    const Frame& f = capture.frames[i];
    const std::string ptr = Child(Child("/frames", i), "mask");
    auto it = cache.find(f.mask);
    if (it == cache.end()) {
        auto mask = ReadMask(capture.Resolve(f.mask));
        ImageInfo mi;
        if (mask.ok()) mi = {mask->width, mask->height, 1, true};
        else report.Add(ptr, std::string(mask.status().message()));
        it = cache.emplace(f.mask, mi).first;
    }
    if (!it->second.width) return;
    std::string problem =
        ShapeProblem(capture.cameras[f.camera], "mask", it->second.width, it->second.height, it->second.channels);
    if (!problem.empty()) report.Add(ptr, problem);
}

}  // namespace

void CheckCaptureFiles(const Capture& capture, ManifestReport& report) {
    std::map<std::string, ImageInfo> mask_cache;
    for (size_t i = 0; i < capture.frames.size(); ++i) {
        const Frame& f = capture.frames[i];
        const std::string ptr = Child(Child("/frames", i), "image");
        auto info = ReadImageInfo(capture.Resolve(f.image));
        std::string problem;
        if (!info.ok()) problem = std::string(info.status().message());
        else problem = ShapeProblem(capture.cameras[f.camera], "image", info->width, info->height, info->channels);
        if (problem.empty()) {
            // Decoding every pixel catches truncated files and NaN values.
            auto image = ReadImage(capture.Resolve(f.image));
            if (!image.ok()) problem = std::string(image.status().message());
        }
        if (!problem.empty()) report.Add(ptr, problem);
        if (!f.mask.empty()) CheckFrameMask(capture, i, mask_cache, report);
    }
    auto strands = geometry::ReadStrands(capture.Resolve(capture.hair.strands));
    if (!strands.ok()) report.Add("/hair/strands", std::string(strands.status().message()));
    if (capture.head) {
        auto head = geometry::ReadHeadMesh(capture.Resolve(capture.head->mesh));
        if (!head.ok()) report.Add("/head/mesh", std::string(head.status().message()));
        if (!capture.head->albedo_texture.empty()) {
            auto texture = ReadImage(capture.Resolve(capture.head->albedo_texture));
            const std::string problem = !texture.ok() ? std::string(texture.status().message())
                : head.ok()                           ? HeadTextureProblem(*texture, head->has_uvs())
                                                      : "";
            if (!problem.empty()) report.Add("/head/albedo_texture", problem);
        }
    }
}

std::string HeadTextureProblem(const Image& image, bool mesh_has_uvs) {
    if (!mesh_has_uvs) return "the head mesh has no texture coordinates to map it with";
    if (image.channels != 3 && image.channels != 4)
        return StrCat("needs 3 or 4 channels (linear RGB), found ", image.channels);
    if (image.width < 1 || image.height < 1) return "the image is empty";
    size_t outside = 0;
    for (size_t i = 0; i < size_t(image.width) * size_t(image.height); ++i)
        for (int c = 0; c < 3; ++c) {
            const float v = image.pixels[i * size_t(image.channels) + size_t(c)];
            outside += !(v >= 0.f && v <= 1.f);
        }
    if (outside > 0) return StrCat(outside, " values lie outside [0, 1] (a linear albedo) or are not finite");
    return "";
}

StatusOr<Image> ReadFrameImage(const Capture& capture, size_t frame) {
    const Frame& f = capture.frames.at(frame);
    const std::string ptr = Child(Child("/frames", frame), "image");
    // One read: the header's pixel budget is checked before decoding, the shape right after.
    GROOMLIGHT_ASSIGN_OR_RETURN(Image image, Annotate(ReadImage(capture.Resolve(f.image)), ptr + ": "));
    std::string problem = ShapeProblem(capture.cameras[f.camera], "image", image.width, image.height, image.channels);
    if (!problem.empty())
        return absl::InvalidArgumentError(StrCat(ptr, ": '", capture.Resolve(f.image).string(), "': ", problem));
    return image;
}

StatusOr<Image> ReadFrameMask(const Capture& capture, size_t frame) {
    const Frame& f = capture.frames.at(frame);
    const std::string ptr = Child(Child("/frames", frame), "mask");
    if (f.mask.empty()) return absl::InvalidArgumentError(StrCat(ptr, ": this frame has no hair mask"));
    GROOMLIGHT_ASSIGN_OR_RETURN(Image mask, Annotate(ReadMask(capture.Resolve(f.mask)), ptr + ": "));
    std::string problem = ShapeProblem(capture.cameras[f.camera], "mask", mask.width, mask.height, 1);
    if (!problem.empty())
        return absl::InvalidArgumentError(StrCat(ptr, ": '", capture.Resolve(f.mask).string(), "': ", problem));
    return mask;
}

}  // namespace groomlight::capture
