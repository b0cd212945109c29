// The head's albedo as an image over its mesh's texture coordinates (capture.json
// head.albedo_texture): linear RGB, looked up bilinearly at a head hit's barycentrics, repeating
// outside [0, 1] and with v = 0 on the image's last row (the OBJ and pbrt convention).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/image_io.h"
#include "core/geometry/head_mesh.h"

namespace groomlight::render {

class HeadTexture {
public:
    /// Fails naming `field` unless the image suits (capture::HeadTextureProblem).
    static StatusOr<std::shared_ptr<const HeadTexture>> Create(const capture::Image& image,
                                                               const geometry::HeadMesh& mesh,
                                                               const std::string& field);

    /// The albedo at barycentrics (b1, b2) of `triangle` (its vertices weigh 1 - b1 - b2, b1, b2).
    Vec3f At(uint32_t triangle, float b1, float b2) const;
    /// The texture's mean albedo (what a uniform head would need to look alike on average).
    Vec3f mean() const { return mean_; }

private:
    HeadTexture() = default;
    Vec3f Texel(int x, int y) const;

    int width_ = 0, height_ = 0;
    std::vector<Vec3f> texels_;  ///< rows top to bottom
    std::vector<std::array<Vec2f, 3>> triangle_uvs_;
    Vec3f mean_;
};

}  // namespace groomlight::render
