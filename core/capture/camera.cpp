#include "core/capture/camera.h"

#include <cmath>

namespace groomlight::capture {

bool Camera::has_distortion() const {
    for (double d : distortion)
        if (d != 0) return true;
    return false;
}

Vec3d Camera::WorldToCamera(const Vec3d& p) const {
    return {R[0][0] * p.x + R[0][1] * p.y + R[0][2] * p.z + t.x, R[1][0] * p.x + R[1][1] * p.y + R[1][2] * p.z + t.y,
            R[2][0] * p.x + R[2][1] * p.y + R[2][2] * p.z + t.z};
}

Vec3d Camera::CameraToWorldDirection(const Vec3d& d) const {
    return {R[0][0] * d.x + R[1][0] * d.y + R[2][0] * d.z, R[0][1] * d.x + R[1][1] * d.y + R[2][1] * d.z,
            R[0][2] * d.x + R[1][2] * d.y + R[2][2] * d.z};
}

Vec3d Camera::Position() const { return -CameraToWorldDirection(t); }

Vec2<double> Camera::Distort(Vec2<double> xn) const {
    const auto [k1, k2, p1, p2, k3] = distortion;
    double x = xn.x, y = xn.y, r2 = x * x + y * y;
    double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

Vec2<double> Camera::Undistort(Vec2<double> xd) const {
    if (!has_distortion()) return xd;
    const auto [k1, k2, p1, p2, k3] = distortion;
    Vec2<double> x = xd;
    for (int iter = 0; iter < 30; ++iter) {
        Vec2<double> f = Distort(x);
        double ex = f.x - xd.x, ey = f.y - xd.y;
        if (ex * ex + ey * ey < 1e-26) break;
        double r2 = x.x * x.x + x.y * x.y;
        double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
        double dradial_dr2 = k1 + r2 * (2 * k2 + 3 * k3 * r2);
        double drx = dradial_dr2 * 2 * x.x, dry = dradial_dr2 * 2 * x.y;
        double j00 = radial + x.x * drx + 2 * p1 * x.y + 6 * p2 * x.x;
        double j01 = x.x * dry + 2 * p1 * x.x + 2 * p2 * x.y;
        double j10 = x.y * drx + 2 * p1 * x.x + 2 * p2 * x.y;
        double j11 = radial + x.y * dry + 6 * p1 * x.y + 2 * p2 * x.x;
        double det = j00 * j11 - j01 * j10;
        if (std::abs(det) < 1e-15) break;  // fold of the distortion model: stop where we are
        x.x -= (j11 * ex - j01 * ey) / det;
        x.y -= (-j10 * ex + j00 * ey) / det;
    }
    return x;
}

std::optional<Vec2<double>> Camera::Project(const Vec3d& world) const {
    Vec3d pc = WorldToCamera(world);
    if (!(pc.z > 1e-12)) return std::nullopt;
    Vec2<double> xd = Distort({pc.x / pc.z, pc.y / pc.z});
    return Vec2<double>{fx * xd.x + skew * xd.y + cx, fy * xd.y + cy};
}

Vec3d Camera::PixelDirection(double px, double py) const {
    double yd = (py - cy) / fy;
    double xd = (px - cx - skew * yd) / fx;
    Vec2<double> xn = Undistort({xd, yd});
    return Normalize(CameraToWorldDirection(Vec3d(xn.x, xn.y, 1.0)));
}

Camera Camera::LookAt(const std::string& id, int width, int height, const Vec3d& eye, const Vec3d& target,
                      const Vec3d& up, double fov_y_degrees) {
    Camera cam;
    cam.id = id;
    cam.width = width;
    cam.height = height;
    Vec3d f = Normalize(target - eye);
    Vec3d r = Normalize(Cross(f, up));  // image right
    Vec3d d = Cross(f, r);  // image down
    cam.R = {{{r.x, r.y, r.z}, {d.x, d.y, d.z}, {f.x, f.y, f.z}}};
    cam.t = -Vec3d(Dot(r, eye), Dot(d, eye), Dot(f, eye));
    cam.fy = cam.fx = 0.5 * height / std::tan(0.5 * fov_y_degrees * M_PI / 180.0);
    cam.cx = 0.5 * width - 0.5;
    cam.cy = 0.5 * height - 0.5;
    return cam;
}

}  // namespace groomlight::capture
