#include "core/capture/camera_formats.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/json_limits.h"
#include "core/base/strings.h"
#include "core/capture/light_stage.h"

namespace groomlight::capture {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// ---- rotations ----

std::array<double, 4> QuaternionOf(const Mat3d& R) {  // w, x, y, z; the largest diagonal term is the pivot
    const double tr = R[0][0] + R[1][1] + R[2][2];
    std::array<double, 4> q;
    if (tr > 0) {
        const double s = 2 * std::sqrt(tr + 1);
        q = {s / 4, (R[2][1] - R[1][2]) / s, (R[0][2] - R[2][0]) / s, (R[1][0] - R[0][1]) / s};
    } else if (R[0][0] > R[1][1] && R[0][0] > R[2][2]) {
        const double s = 2 * std::sqrt(1 + R[0][0] - R[1][1] - R[2][2]);
        q = {(R[2][1] - R[1][2]) / s, s / 4, (R[0][1] + R[1][0]) / s, (R[0][2] + R[2][0]) / s};
    } else if (R[1][1] > R[2][2]) {
        const double s = 2 * std::sqrt(1 + R[1][1] - R[0][0] - R[2][2]);
        q = {(R[0][2] - R[2][0]) / s, (R[0][1] + R[1][0]) / s, s / 4, (R[1][2] + R[2][1]) / s};
    } else {
        const double s = 2 * std::sqrt(1 + R[2][2] - R[0][0] - R[1][1]);
        q = {(R[1][0] - R[0][1]) / s, (R[0][2] + R[2][0]) / s, (R[1][2] + R[2][1]) / s, s / 4};
    }
    return q;
}

StatusOr<Mat3d> RotationOf(std::array<double, 4> q, const std::string& where) {
    const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(n > 1e-12) || !std::isfinite(n))
        return absl::InvalidArgumentError(StrCat(where, ": not a rotation quaternion"));
    for (double& v : q) v /= n;
    const auto [w, x, y, z] = q;
    return Mat3d{{{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
                  {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
                  {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}}};
}

std::string Stem(const std::string& name) { return fs::path(name).stem().string(); }

Status CheckIntrinsics(const Camera& c, const std::string& where) {
    if (c.width <= 0 || c.height <= 0 || c.width > 16384 || c.height > 16384)
        return absl::InvalidArgumentError(StrCat(where, ": image size ", c.width, "x", c.height, " (1 to 16384)"));
    for (double v : {c.fx, c.fy, c.cx, c.cy})
        if (!std::isfinite(v)) return absl::InvalidArgumentError(StrCat(where, ": non-finite intrinsics"));
    if (!(c.fx > 0 && c.fy > 0)) return absl::InvalidArgumentError(StrCat(where, ": focal lengths must be positive"));
    return Status();
}

// ---- COLMAP models: parameters <-> intrinsics ----

struct ColmapModel {
    const char* name;
    int id;
    size_t params;
};
constexpr ColmapModel kColmapModels[] = {
    {"SIMPLE_PINHOLE", 0, 3}, {"PINHOLE", 1, 4}, {"SIMPLE_RADIAL", 2, 4}, {"RADIAL", 3, 5}, {"OPENCV", 4, 8}};

StatusOr<ColmapModel> ColmapModelNamed(const std::string& name, int id, const std::string& where) {
    for (const ColmapModel& m : kColmapModels)
        if (m.name == name || m.id == id) return m;
    return absl::UnimplementedError(
        StrCat(where, ": camera model ", name.empty() ? std::to_string(id) : name,
               " is not read (PINHOLE, SIMPLE_PINHOLE, SIMPLE_RADIAL, RADIAL and OPENCV are)"));
}

Camera IntrinsicsFromColmap(const ColmapModel& m, const std::vector<double>& p, int width, int height) {
    Camera c;
    c.width = width;
    c.height = height;
    const bool one_focal = m.id == 0 || m.id == 2 || m.id == 3;
    c.fx = p[0];
    c.fy = one_focal ? p[0] : p[1];
    c.cx = (one_focal ? p[1] : p[2]) - 0.5;
    c.cy = (one_focal ? p[2] : p[3]) - 0.5;
    if (m.id == 2) c.distortion[0] = p[3];
    if (m.id == 3) c.distortion[0] = p[3], c.distortion[1] = p[4];
    if (m.id == 4) c.distortion = {p[4], p[5], p[6], p[7], 0};
    return c;
}

// PINHOLE without distortion, OPENCV with; COLMAP has no skew and OPENCV no k3.
StatusOr<std::pair<ColmapModel, std::vector<double>>> ColmapOf(const Camera& c) {
    if (c.skew != 0 || c.distortion[4] != 0)
        return absl::InvalidArgumentError(
            StrCat("camera '", c.id, "': COLMAP's PINHOLE and OPENCV models hold no skew and no k3"));
    std::vector<double> p = {c.fx, c.fy, c.cx + 0.5, c.cy + 0.5};
    if (!c.has_distortion()) return std::make_pair(kColmapModels[1], p);
    for (int k = 0; k < 4; ++k) p.push_back(c.distortion[size_t(k)]);
    return std::make_pair(kColmapModels[4], p);
}

// One image of a model: its camera's intrinsics under the image's name, with its pose.
StatusOr<Camera> PosedCamera(const std::map<int64_t, Camera>& intrinsics, int64_t camera_id,
                             const std::array<double, 4>& q, const Vec3d& t, const std::string& name,
                             const std::string& where) {
    auto it = intrinsics.find(camera_id);
    if (it == intrinsics.end())
        return absl::InvalidArgumentError(StrCat(where, ": CAMERA_ID ", camera_id, " is not in the cameras file"));
    Camera c = it->second;
    c.id = Stem(name);
    GROOMLIGHT_ASSIGN_OR_RETURN(c.R, RotationOf(q, where));
    c.t = t;
    return c;
}

// ---- COLMAP text ----

StatusOr<std::vector<std::string>> DataLines(const fs::path& file) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(file, uint64_t{1} << 30));
    std::istringstream in(std::string(bytes.begin(), bytes.end()));
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (!line.empty() && line[0] == '#') continue;
        lines.push_back(line);
    }
    return lines;
}

StatusOr<std::vector<Camera>> ReadColmapText(const fs::path& dir) {
    std::map<int64_t, Camera> intrinsics;
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<std::string> cams, DataLines(dir / "cameras.txt"));
    for (size_t n = 0; n < cams.size(); ++n) {
        if (cams[n].find_first_not_of(" \t") == std::string::npos) continue;
        const std::string where = StrCat((dir / "cameras.txt").string(), " data line ", n + 1);
        std::istringstream row(cams[n]);
        int64_t id = 0;
        std::string model;
        int w = 0, h = 0;
        if (!(row >> id >> model >> w >> h))
            return absl::InvalidArgumentError(StrCat(where, ": expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS..."));
        GROOMLIGHT_ASSIGN_OR_RETURN(ColmapModel m, ColmapModelNamed(model, -1, where));
        std::vector<double> p(m.params);
        for (double& v : p)
            if (!(row >> v))
                return absl::InvalidArgumentError(StrCat(where, ": ", model, " has ", m.params, " parameters"));
        intrinsics[id] = IntrinsicsFromColmap(m, p, w, h);
        GROOMLIGHT_RETURN_IF_ERROR(CheckIntrinsics(intrinsics[id], where));
    }
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<std::string> images, DataLines(dir / "images.txt"));
    std::vector<Camera> out;
    for (size_t n = 0; n + 1 <= images.size(); n += 2) {  // the image line, then its points line
        if (images[n].find_first_not_of(" \t") == std::string::npos) break;
        const std::string where = StrCat((dir / "images.txt").string(), " image line ", n + 1);
        std::istringstream row(images[n]);
        int64_t image_id = 0, camera_id = 0;
        std::array<double, 4> q{};
        Vec3d t;
        std::string name;
        if (!(row >> image_id >> q[0] >> q[1] >> q[2] >> q[3] >> t.x >> t.y >> t.z >> camera_id >> name))
            return absl::InvalidArgumentError(StrCat(where, ": expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME"));
        GROOMLIGHT_ASSIGN_OR_RETURN(Camera c, PosedCamera(intrinsics, camera_id, q, t, name, where));
        out.push_back(std::move(c));
    }
    return out;
}

// ---- COLMAP binary ----

StatusOr<std::vector<Camera>> ReadColmapBinary(const fs::path& dir) {
    std::map<int64_t, Camera> intrinsics;
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> cam_bytes, ReadFileBytes(dir / "cameras.bin", uint64_t{1} << 30));
    BinaryReader cr(cam_bytes, (dir / "cameras.bin").string());
    GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t num_cameras, cr.Read<uint64_t>("num_cameras"));
    GROOMLIGHT_RETURN_IF_ERROR(cr.Require(size_t(std::min<uint64_t>(num_cameras, cam_bytes.size())) * 24, "cameras"));
    for (uint64_t k = 0; k < num_cameras; ++k) {
        GROOMLIGHT_ASSIGN_OR_RETURN(int32_t id, cr.Read<int32_t>("camera_id"));
        GROOMLIGHT_ASSIGN_OR_RETURN(int32_t model_id, cr.Read<int32_t>("model_id"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t w, cr.Read<uint64_t>("width"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t h, cr.Read<uint64_t>("height"));
        const std::string where = StrCat(cr.label(), ": camera ", id);
        GROOMLIGHT_ASSIGN_OR_RETURN(ColmapModel m, ColmapModelNamed("", model_id, where));
        std::vector<double> p;
        GROOMLIGHT_RETURN_IF_ERROR(cr.ReadArray(m.params, "params", p));
        intrinsics[id] =
            IntrinsicsFromColmap(m, p, int(std::min<uint64_t>(w, 1 << 30)), int(std::min<uint64_t>(h, 1 << 30)));
        GROOMLIGHT_RETURN_IF_ERROR(CheckIntrinsics(intrinsics[id], where));
    }
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> img_bytes, ReadFileBytes(dir / "images.bin", uint64_t{1} << 32));
    BinaryReader ir(img_bytes, (dir / "images.bin").string());
    GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t num_images, ir.Read<uint64_t>("num_reg_images"));
    std::vector<Camera> out;
    for (uint64_t k = 0; k < num_images; ++k) {
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t image_id, ir.Read<uint32_t>("image_id"));
        std::vector<double> qt;
        GROOMLIGHT_RETURN_IF_ERROR(ir.ReadArray(7, "qvec and tvec", qt));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t camera_id, ir.Read<uint32_t>("camera_id"));
        std::string name;
        for (;;) {
            GROOMLIGHT_ASSIGN_OR_RETURN(char ch, ir.Read<char>("name"));
            if (ch == '\0') break;
            name.push_back(ch);
        }
        GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t points, ir.Read<uint64_t>("num_points2D"));
        if (points > ir.remaining() / 24) return ir.Error("num_points2D", "more points than the file holds");
        GROOMLIGHT_RETURN_IF_ERROR(ir.Seek(ir.offset() + size_t(points) * 24, "points2D"));
        const std::string where = StrCat(ir.label(), ": image ", image_id);
        GROOMLIGHT_ASSIGN_OR_RETURN(
            Camera c,
            PosedCamera(intrinsics, camera_id, {qt[0], qt[1], qt[2], qt[3]}, Vec3d(qt[4], qt[5], qt[6]), name, where));
        out.push_back(std::move(c));
    }
    return out;
}

// ---- nerfstudio ----

// OpenGL camera axes (y up, z back) are ours with y and z negated.
Camera NerfstudioPose(Camera c, const json& m) {
    Mat3d c2w{};
    Vec3d centre(m[0][3].get<double>(), m[1][3].get<double>(), m[2][3].get<double>());
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k)
            c2w[size_t(r)][size_t(k)] = m[size_t(r)][size_t(k)].get<double>() * (k == 0 ? 1 : -1);
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) c.R[size_t(r)][size_t(k)] = c2w[size_t(k)][size_t(r)];
    c.t = Vec3d(-(c.R[0][0] * centre.x + c.R[0][1] * centre.y + c.R[0][2] * centre.z),
                -(c.R[1][0] * centre.x + c.R[1][1] * centre.y + c.R[1][2] * centre.z),
                -(c.R[2][0] * centre.x + c.R[2][1] * centre.y + c.R[2][2] * centre.z));
    return c;
}

StatusOr<Camera> NerfstudioIntrinsics(const json& top, const json& frame, const std::string& where) {
    auto get = [&](const char* key, double fallback) {
        if (frame.contains(key)) return frame[key].get<double>();
        if (top.contains(key)) return top[key].get<double>();
        return fallback;
    };
    const std::string model = frame.value("camera_model", top.value("camera_model", std::string("OPENCV")));
    if (model != "OPENCV" && model != "PINHOLE")
        return absl::UnimplementedError(StrCat(where, ": camera_model ", model, " is not read (PINHOLE, OPENCV)"));
    Camera c;
    c.width = int(get("w", 0));
    c.height = int(get("h", 0));
    c.fx = get("fl_x", 0);
    c.fy = get("fl_y", c.fx);
    c.cx = get("cx", c.width / 2.0) - 0.5;
    c.cy = get("cy", c.height / 2.0) - 0.5;
    if (get("k4", 0) != 0) return absl::UnimplementedError(StrCat(where, ": k4 is not in our distortion model"));
    c.distortion = {get("k1", 0), get("k2", 0), get("p1", 0), get("p2", 0), get("k3", 0)};
    GROOMLIGHT_RETURN_IF_ERROR(CheckIntrinsics(c, where));
    return c;
}

}  // namespace

StatusOr<std::vector<Camera>> ReadNerfstudio(const fs::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path, uint64_t{256} << 20));
    const std::string text(bytes.begin(), bytes.end());
    GROOMLIGHT_RETURN_IF_ERROR(CheckJsonNesting(text, path.string()));
    const json doc = json::parse(text, nullptr, false);
    if (doc.is_discarded() || !doc.is_object() || !doc.contains("frames") || !doc["frames"].is_array())
        return absl::InvalidArgumentError(StrCat("'", path.string(), "': not a transforms.json (no \"frames\" array)"));
    std::vector<Camera> out;
    try {
        for (size_t i = 0; i < doc["frames"].size(); ++i) {
            const json& f = doc["frames"][i];
            const std::string where = StrCat("'", path.string(), "' /frames/", i);
            const json& m = f.at("transform_matrix");
            if (!m.is_array() || m.size() < 3)
                return absl::InvalidArgumentError(StrCat(where, "/transform_matrix: a 4x4 matrix"));
            GROOMLIGHT_ASSIGN_OR_RETURN(Camera c, NerfstudioIntrinsics(doc, f, where));
            c = NerfstudioPose(c, m);
            c.id = Stem(f.at("file_path").get<std::string>());
            out.push_back(std::move(c));
        }
    } catch (const json::exception& e) {
        return absl::InvalidArgumentError(StrCat("'", path.string(), "': ", e.what()));
    }
    return out;
}

Status WriteNerfstudio(const std::vector<Camera>& cameras, const fs::path& path) {
    json frames = json::array();
    for (const Camera& c : cameras) {
        if (c.skew != 0) return absl::InvalidArgumentError(StrCat("camera '", c.id, "': nerfstudio holds no skew"));
        const Vec3d centre = c.Position();
        json m = json::array();
        for (int r = 0; r < 3; ++r) {  // camera-to-world = R^T, columns y and z negated
            m.push_back({c.R[0][size_t(r)], -c.R[1][size_t(r)], -c.R[2][size_t(r)], centre[size_t(r)]});
        }
        m.push_back({0.0, 0.0, 0.0, 1.0});
        frames.push_back({{"file_path", "images/" + c.id + ".png"},
                          {"transform_matrix", m},
                          {"camera_model", "OPENCV"},
                          {"w", c.width},
                          {"h", c.height},
                          {"fl_x", c.fx},
                          {"fl_y", c.fy},
                          {"cx", c.cx + 0.5},
                          {"cy", c.cy + 0.5},
                          {"k1", c.distortion[0]},
                          {"k2", c.distortion[1]},
                          {"p1", c.distortion[2]},
                          {"p2", c.distortion[3]},
                          {"k3", c.distortion[4]}});
    }
    const std::string text = json{{"frames", frames}}.dump(1, ' ');
    return WriteFileBytesAtomically(path, text.data(), text.size());
}

StatusOr<std::vector<Camera>> ReadColmap(const fs::path& dir) {
    std::error_code ec;
    if (fs::exists(dir / "cameras.bin", ec) && fs::exists(dir / "images.bin", ec)) return ReadColmapBinary(dir);
    if (fs::exists(dir / "cameras.txt", ec) && fs::exists(dir / "images.txt", ec)) return ReadColmapText(dir);
    return absl::NotFoundError(
        StrCat("'", dir.string(), "': no COLMAP model (cameras.bin + images.bin or cameras.txt + images.txt)"));
}

Status WriteColmapText(const std::vector<Camera>& cameras, const fs::path& dir) {
    std::ostringstream cams, images;
    cams.precision(17);
    images.precision(17);
    cams << "# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[] (written by groomlight)\n";
    images << "# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then the (empty) POINTS2D line\n";
    for (size_t i = 0; i < cameras.size(); ++i) {
        const Camera& c = cameras[i];
        GROOMLIGHT_ASSIGN_OR_RETURN(auto model, ColmapOf(c));
        cams << i + 1 << " " << model.first.name << " " << c.width << " " << c.height;
        for (double p : model.second) cams << " " << p;
        cams << "\n";
        const auto q = QuaternionOf(c.R);
        images << i + 1 << " " << q[0] << " " << q[1] << " " << q[2] << " " << q[3] << " " << c.t.x << " " << c.t.y
               << " " << c.t.z << " " << i + 1 << " " << c.id << ".png\n\n";
    }
    std::error_code ec;
    fs::create_directories(dir, ec);
    const std::string a = cams.str(), b = images.str();
    GROOMLIGHT_RETURN_IF_ERROR(WriteFileBytesAtomically(dir / "cameras.txt", a.data(), a.size()));
    return WriteFileBytesAtomically(dir / "images.txt", b.data(), b.size());
}

Status WriteColmapBinary(const std::vector<Camera>& cameras, const fs::path& dir) {
    std::vector<uint8_t> cams, images;
    AppendBytes(cams, uint64_t(cameras.size()));
    AppendBytes(images, uint64_t(cameras.size()));
    for (size_t i = 0; i < cameras.size(); ++i) {
        const Camera& c = cameras[i];
        GROOMLIGHT_ASSIGN_OR_RETURN(auto model, ColmapOf(c));
        AppendBytes(cams, int32_t(i + 1));
        AppendBytes(cams, int32_t(model.first.id));
        AppendBytes(cams, uint64_t(c.width));
        AppendBytes(cams, uint64_t(c.height));
        for (double p : model.second) AppendBytes(cams, p);
        AppendBytes(images, uint32_t(i + 1));
        for (double v : QuaternionOf(c.R)) AppendBytes(images, v);
        for (double v : {c.t.x, c.t.y, c.t.z}) AppendBytes(images, v);
        AppendBytes(images, uint32_t(i + 1));
        for (char ch : c.id + ".png") AppendBytes(images, ch);
        AppendBytes(images, '\0');
        AppendBytes(images, uint64_t(0));
    }
    std::error_code ec;
    fs::create_directories(dir, ec);
    GROOMLIGHT_RETURN_IF_ERROR(WriteFileBytesAtomically(dir / "cameras.bin", cams.data(), cams.size()));
    return WriteFileBytesAtomically(dir / "images.bin", images.data(), images.size());
}

StatusOr<std::vector<Camera>> ReadCameras(const fs::path& path) {
    std::error_code ec;
    if (fs::is_directory(path, ec)) return ReadColmap(path);
    return ReadNerfstudio(path);
}

namespace {

std::string LightId(size_t i) {
    char buf[24];  // "L" and any size_t
    std::snprintf(buf, sizeof buf, "L%03zu", i);
    return buf;
}

StatusOr<std::vector<PointLight>> ReadLightCsv(const fs::path& path, const Vec3d& default_intensity) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<std::string> lines, DataLines(path));
    std::vector<PointLight> out;
    for (size_t n = 0; n < lines.size(); ++n) {
        std::string line = lines[n];
        if (line.find_first_not_of(" \t") == std::string::npos || line.rfind("id", 0) == 0) continue;
        std::replace(line.begin(), line.end(), ',', ' ');
        std::istringstream row(line);
        PointLight l;
        if (!(row >> l.id >> l.position.x >> l.position.y >> l.position.z))
            return absl::InvalidArgumentError(
                StrCat("'", path.string(), "' line ", n + 1, ": expected id,x,y,z[,r,g,b]"));
        l.intensity = default_intensity;
        if (Vec3d i; row >> i.x) {
            if (!(row >> i.y >> i.z))
                return absl::InvalidArgumentError(
                    StrCat("'", path.string(), "' line ", n + 1, ": r,g,b: three values"));
            l.intensity = i;
        }
        out.push_back(l);
    }
    return out;
}

StatusOr<std::vector<PointLight>> ReadLightJson(const fs::path& path, const Vec3d& default_intensity) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path, uint64_t{64} << 20));
    const std::string text(bytes.begin(), bytes.end());
    GROOMLIGHT_RETURN_IF_ERROR(CheckJsonNesting(text, path.string()));
    const json doc = json::parse(text, nullptr, false);
    std::vector<PointLight> out;
    if (doc.is_object() && doc.contains("positions")) {  // a light-stage layout
        GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<Vec3d> positions, ReadLightStagePositions(path));
        for (size_t i = 0; i < positions.size(); ++i) out.push_back({LightId(i), positions[i], default_intensity});
        return out;
    }
    if (!doc.is_object() || !doc.contains("lights") || !doc["lights"].is_array())
        return absl::InvalidArgumentError(
            StrCat("'", path.string(), "': expected {\"lights\": [...]} or a light-stage {\"positions\": [...]}"));
    try {
        for (size_t i = 0; i < doc["lights"].size(); ++i) {
            const json& l = doc["lights"][i];
            const json& p = l.at("position");
            PointLight light{l.value("id", LightId(i)), Vec3d(p.at(0), p.at(1), p.at(2)), default_intensity};
            if (l.contains("intensity")) {
                const json& q = l["intensity"];
                light.intensity = Vec3d(q.at(0), q.at(1), q.at(2));
            }
            out.push_back(light);
        }
    } catch (const json::exception& e) {
        return absl::InvalidArgumentError(StrCat("'", path.string(), "': ", e.what()));
    }
    return out;
}

}  // namespace

StatusOr<std::vector<PointLight>> ReadLightTable(const fs::path& path, const Vec3d& default_intensity) {
    const std::string ext = path.extension().string();
    GROOMLIGHT_ASSIGN_OR_RETURN(
        std::vector<PointLight> lights,
        ext == ".csv" ? ReadLightCsv(path, default_intensity) : ReadLightJson(path, default_intensity));
    if (lights.empty()) return absl::InvalidArgumentError(StrCat("'", path.string(), "': no lights"));
    for (const PointLight& l : lights)
        for (double v : {l.position.x, l.position.y, l.position.z, l.intensity.x, l.intensity.y, l.intensity.z})
            if (!std::isfinite(v))
                return absl::InvalidArgumentError(StrCat("'", path.string(), "': light ", l.id, ": non-finite value"));
    return lights;
}

Status WriteLightTableJson(const std::vector<PointLight>& lights, const fs::path& path) {
    json arr = json::array();
    for (const PointLight& l : lights)
        arr.push_back({{"id", l.id},
                       {"position", {l.position.x, l.position.y, l.position.z}},
                       {"intensity", {l.intensity.x, l.intensity.y, l.intensity.z}}});
    const std::string text = json{{"lights", arr}}.dump(1, ' ');
    return WriteFileBytesAtomically(path, text.data(), text.size());
}

}  // namespace groomlight::capture
