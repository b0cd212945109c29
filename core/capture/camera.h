// Pinhole cameras with OpenCV radial-tangential distortion, in the capture manifest's convention
// (DESIGN.md 3.1, formats.md 2): world_to_camera = [R | t] maps world points to camera points,
// camera axes x right, y down, z forward; pixel centres at integer coordinates.
#pragma once

#include <array>
#include <optional>
#include <string>

#include "core/base/vec.h"

namespace groomlight::capture {

using Mat3d = std::array<std::array<double, 3>, 3>;

struct Camera {
    std::string id;
    int width = 0, height = 0;
    double fx = 1, fy = 1, cx = 0, cy = 0, skew = 0;
    Mat3d R{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};  ///< world -> camera rotation
    Vec3d t;  ///< world -> camera translation
    std::array<double, 5> distortion{};  ///< k1, k2, p1, p2, k3 (all 0 = none)

    bool has_distortion() const;
    /// Camera centre in world coordinates (-R^T t).
    Vec3d Position() const;
    Vec3d WorldToCamera(const Vec3d& p) const;
    /// Rotates a camera-space direction into world space (R^T d).
    Vec3d CameraToWorldDirection(const Vec3d& d) const;

    /// Applies the distortion model to normalised image coordinates (x/z, y/z).
    Vec2<double> Distort(Vec2<double> xn) const;
    /// Inverts Distort by Newton iteration; exact to ~1e-12 inside the image for sane models.
    Vec2<double> Undistort(Vec2<double> xd) const;

    /// Pixel coordinates of a world point, or nothing when it lies behind the camera.
    std::optional<Vec2<double>> Project(const Vec3d& world) const;
    /// Unit world-space direction of the ray through pixel coordinates (px, py).
    Vec3d PixelDirection(double px, double py) const;

    /// Builds a camera at `eye` looking at `target` with `up` roughly up in the image, with a
    /// vertical field of view in degrees and the principal point at the image centre.
    static Camera LookAt(const std::string& id, int width, int height, const Vec3d& eye, const Vec3d& target,
                         const Vec3d& up, double fov_y_degrees);
};

}  // namespace groomlight::capture
