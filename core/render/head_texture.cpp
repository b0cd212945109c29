#include "core/render/head_texture.h"

#include <cmath>

#include "core/base/strings.h"
#include "core/capture/manifest.h"

namespace groomlight::render {

StatusOr<std::shared_ptr<const HeadTexture>> HeadTexture::Create(const capture::Image& image,
                                                                 const geometry::HeadMesh& mesh,
                                                                 const std::string& field) {
    if (const std::string problem = capture::HeadTextureProblem(image, mesh.has_uvs()); !problem.empty())
        return absl::InvalidArgumentError(StrCat(field, ": ", problem));
    std::shared_ptr<HeadTexture> t(new HeadTexture());
    t->width_ = image.width;
    t->height_ = image.height;
    t->texels_.reserve(size_t(image.width) * image.height);
    Vec3d sum;
    for (size_t i = 0; i < size_t(image.width) * image.height; ++i) {
        const float* p = &image.pixels[i * size_t(image.channels)];
        t->texels_.emplace_back(p[0], p[1], p[2]);
        sum += Vec3d(t->texels_.back());
    }
    t->mean_ = Vec3f(sum / double(t->texels_.size()));
    t->triangle_uvs_.reserve(mesh.triangles.size());
    for (const auto& tri : mesh.triangles)
        t->triangle_uvs_.push_back({mesh.uvs[tri[0]], mesh.uvs[tri[1]], mesh.uvs[tri[2]]});
    return std::shared_ptr<const HeadTexture>(std::move(t));
}

Vec3f HeadTexture::Texel(int x, int y) const {
    x = ((x % width_) + width_) % width_;
    y = ((y % height_) + height_) % height_;
    return texels_[size_t(y) * width_ + x];
}

Vec3f HeadTexture::At(uint32_t triangle, float b1, float b2) const {
    if (triangle >= triangle_uvs_.size()) return mean_;
    const auto& uv = triangle_uvs_[triangle];
    const float b0 = 1.f - b1 - b2;
    const float s = uv[0].x * b0 + uv[1].x * b1 + uv[2].x * b2, t = uv[0].y * b0 + uv[1].y * b1 + uv[2].y * b2;
    // Texel centres at half-integers; v runs up the image.
    const float fx = s * float(width_) - 0.5f, fy = (1.f - t) * float(height_) - 0.5f;
    const float x0 = std::floor(fx), y0 = std::floor(fy);
    const float ax = fx - x0, ay = fy - y0;
    const int ix = int(x0), iy = int(y0);
    return (Texel(ix, iy) * (1 - ax) + Texel(ix + 1, iy) * ax) * (1 - ay) +
        (Texel(ix, iy + 1) * (1 - ax) + Texel(ix + 1, iy + 1) * ax) * ay;
}

}  // namespace groomlight::render
