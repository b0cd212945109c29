// Head meshes (occluder and scalp) loaded through Assimp, which reads both OBJ and PLY -- the two
// formats the capture manifest allows -- and triangulates polygons. (tinyobjloader reads OBJ only.)
#pragma once

#include <array>
#include <filesystem>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"

namespace groomlight::geometry {

struct HeadMesh {
    std::vector<Vec3f> positions;
    std::vector<Vec2f> uvs;  ///< per vertex; empty when the mesh has no texture coordinates
    std::vector<std::array<uint32_t, 3>> triangles;

    bool has_uvs() const { return !uvs.empty(); }
    void Scale(float factor) {
        for (Vec3f& p : positions) p *= factor;
    }
};

/// Loads every mesh in an OBJ or PLY file into one triangle list. NOT_FOUND for a missing file,
/// INVALID_ARGUMENT (naming the file) when Assimp cannot parse it or it has no triangles or
/// non-finite vertices.
StatusOr<HeadMesh> ReadHeadMesh(const std::filesystem::path& path);

/// Writes a Wavefront OBJ (positions, UVs when present, triangles), atomically.
Status WriteHeadMeshObj(const HeadMesh& mesh, const std::filesystem::path& path);

struct ClosestPoint {
    uint32_t triangle = 0;
    float b1 = 0, b2 = 0;  ///< barycentric weights of vertices 1 and 2 (vertex 0: 1 - b1 - b2)
    float distance = 0;
    Vec3f point;
};

/// Closest point on the mesh to each query (brute force over triangles with bounding-sphere
/// culling; fine for the few thousand triangles of a head).
std::vector<ClosestPoint> ClosestPoints(const HeadMesh& mesh, const std::vector<Vec3f>& queries);

}  // namespace groomlight::geometry
