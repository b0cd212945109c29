#include "core/geometry/head_mesh.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <assimp/DefaultIOSystem.h>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "core/base/binary_reader.h"
#include "core/base/strings.h"

namespace groomlight::geometry {

namespace {

// Lets Assimp open only regular files inside the mesh's own folder: a mesh's references (an OBJ's
// mtllib, a glTF's buffers) must not read files elsewhere on the server or block on a FIFO.
class ConfinedIOSystem : public Assimp::DefaultIOSystem {
public:
    explicit ConfinedIOSystem(std::filesystem::path root) : root_(std::move(root)) {}

    bool Exists(const char* file) const override { return Allowed(file) && DefaultIOSystem::Exists(file); }
    Assimp::IOStream* Open(const char* file, const char* mode) override {
        if (!Allowed(file) || std::string_view(mode).find_first_of("wa+") != std::string_view::npos) return nullptr;
        return DefaultIOSystem::Open(file, mode);
    }

private:
    bool Allowed(const char* file) const {
        std::error_code ec;
        return std::filesystem::is_regular_file(file, ec) && PathIsInside(root_, file);
    }

    std::filesystem::path root_;
};

// Face indices are checked here as well as by Assimp's validation: a bad index must never reach
// the scene builder.
Status CheckFaces(const aiMesh& am, const std::filesystem::path& path) {
    for (unsigned f = 0; f < am.mNumFaces; ++f) {
        const aiFace& face = am.mFaces[f];
        for (unsigned k = 0; k < face.mNumIndices; ++k) {
            if (face.mIndices[k] >= am.mNumVertices) {
                return absl::InvalidArgumentError(StrCat("head mesh '", path.string(), "': face ", f,
                                                         " references vertex ", face.mIndices[k], " of ",
                                                         am.mNumVertices));
            }
        }
    }
    return Status();
}

}  // namespace

StatusOr<HeadMesh> ReadHeadMesh(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
        return absl::NotFoundError(StrCat("head mesh '", path.string(), "': file not found"));
    }
    Assimp::Importer importer;
    std::filesystem::path file = std::filesystem::weakly_canonical(path, ec);
    importer.SetIOHandler(new ConfinedIOSystem(file.parent_path()));  // the importer owns it
    // No vertex joining: it would average UVs across seams.
    const aiScene* scene = importer.ReadFile(
        file.string(), aiProcess_Triangulate | aiProcess_SortByPType | aiProcess_ValidateDataStructure);
    if (!scene || !scene->mRootNode) {
        return absl::InvalidArgumentError(
            StrCat("head mesh '", path.string(), "': cannot parse: ", importer.GetErrorString()));
    }
    HeadMesh mesh;
    bool all_have_uvs = true;
    for (unsigned m = 0; m < scene->mNumMeshes; ++m) all_have_uvs &= scene->mMeshes[m]->HasTextureCoords(0);
    for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
        const aiMesh* am = scene->mMeshes[m];
        GROOMLIGHT_RETURN_IF_ERROR(CheckFaces(*am, path));
        auto base = static_cast<uint32_t>(mesh.positions.size());
        for (unsigned v = 0; v < am->mNumVertices; ++v) {
            const aiVector3D& p = am->mVertices[v];
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
                return absl::InvalidArgumentError(
                    StrCat("head mesh '", path.string(), "': vertex ", v, " is not finite"));
            }
            mesh.positions.emplace_back(p.x, p.y, p.z);
            if (all_have_uvs) mesh.uvs.emplace_back(am->mTextureCoords[0][v].x, am->mTextureCoords[0][v].y);
        }
        for (unsigned f = 0; f < am->mNumFaces; ++f) {
            const aiFace& face = am->mFaces[f];
            if (face.mNumIndices != 3) continue;  // points and lines sorted out by SortByPType
            mesh.triangles.push_back({base + face.mIndices[0], base + face.mIndices[1], base + face.mIndices[2]});
        }
    }
    if (mesh.triangles.empty()) {
        return absl::InvalidArgumentError(StrCat("head mesh '", path.string(), "': no triangles"));
    }
    return mesh;
}

namespace {

// Closest point on triangle (a, b, c) to p (Ericson, Real-Time Collision Detection, 5.1.5).
Vec3f ClosestOnTriangle(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c, float& v_out, float& w_out) {
    Vec3f ab = b - a, ac = c - a, ap = p - a;
    float d1 = Dot(ab, ap), d2 = Dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) {
        v_out = 0;
        w_out = 0;
        return a;
    }
    Vec3f bp = p - b;
    float d3 = Dot(ab, bp), d4 = Dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) {
        v_out = 1;
        w_out = 0;
        return b;
    }
    float vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        float v = d1 / (d1 - d3);
        v_out = v;
        w_out = 0;
        return a + ab * v;
    }
    Vec3f cp = p - c;
    float d5 = Dot(ab, cp), d6 = Dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) {
        v_out = 0;
        w_out = 1;
        return c;
    }
    float vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        float w = d2 / (d2 - d6);
        v_out = 0;
        w_out = w;
        return a + ac * w;
    }
    float va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        float w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        v_out = 1 - w;
        w_out = w;
        return b + (c - b) * w;
    }
    float denom = 1.f / (va + vb + vc);
    float v = vb * denom, w = vc * denom;
    v_out = v;
    w_out = w;
    return a + ab * v + ac * w;
}

}  // namespace

Status WriteHeadMeshObj(const HeadMesh& mesh, const std::filesystem::path& path) {
    std::ostringstream out;
    out.precision(9);
    out << "# written by groomlight\n";
    for (const Vec3f& p : mesh.positions) out << "v " << p.x << " " << p.y << " " << p.z << "\n";
    for (const Vec2f& t : mesh.uvs) out << "vt " << t.x << " " << t.y << "\n";
    for (const auto& tri : mesh.triangles) {
        out << "f";
        for (uint32_t v : tri) {
            out << " " << v + 1;
            if (mesh.has_uvs()) out << "/" << v + 1;
        }
        out << "\n";
    }
    std::string text = out.str();
    return WriteFileBytesAtomically(path, text.data(), text.size());
}

std::vector<ClosestPoint> ClosestPoints(const HeadMesh& mesh, const std::vector<Vec3f>& queries) {
    struct Sphere {
        Vec3f c;
        float r;
    };
    std::vector<Sphere> spheres(mesh.triangles.size());
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
        const auto& tri = mesh.triangles[t];
        Vec3f c = (mesh.positions[tri[0]] + mesh.positions[tri[1]] + mesh.positions[tri[2]]) / 3.f;
        float r = 0;
        for (uint32_t v : tri) r = std::max(r, Length(mesh.positions[v] - c));
        spheres[t] = {c, r};
    }
    std::vector<ClosestPoint> out(queries.size());
    for (size_t q = 0; q < queries.size(); ++q) {
        const Vec3f& p = queries[q];
        ClosestPoint best;
        best.distance = INFINITY;
        for (size_t t = 0; t < mesh.triangles.size(); ++t) {
            // A triangle inside a sphere can be no closer than |p - c| - r.
            if (Length(p - spheres[t].c) - spheres[t].r >= best.distance) continue;
            const auto& tri = mesh.triangles[t];
            float b1, b2;
            Vec3f x =
                ClosestOnTriangle(p, mesh.positions[tri[0]], mesh.positions[tri[1]], mesh.positions[tri[2]], b1, b2);
            float d = Length(p - x);
            if (d < best.distance) best = {static_cast<uint32_t>(t), b1, b2, d, x};
        }
        out[q] = best;
    }
    return out;
}

}  // namespace groomlight::geometry
