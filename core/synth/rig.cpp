#include "core/synth/rig.h"

#include <cmath>
#include <limits>

#include "core/base/strings.h"
#include "core/capture/light_stage.h"

namespace groomlight::synth {

constexpr double kPi = 3.14159265358979323846;

std::vector<Vec3d> FibonacciSphere(int n) {
    std::vector<Vec3d> out;
    double golden = kPi * (3.0 - std::sqrt(5.0));
    for (int i = 0; i < n; ++i) {
        double y = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(std::max(0.0, 1 - y * y));
        out.emplace_back(r * std::cos(golden * i), y, r * std::sin(golden * i));
    }
    return out;
}

std::vector<size_t> FarthestPointSubset(const std::vector<Vec3d>& points, size_t count, const Vec3d& start_dir) {
    std::vector<size_t> chosen;
    if (points.empty() || count == 0) return chosen;
    size_t first = 0;
    double best = -std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < points.size(); ++i) {
        double d = Dot(Normalize(points[i]), start_dir);
        if (d > best) {
            best = d;
            first = i;
        }
    }
    std::vector<double> dist(points.size(), std::numeric_limits<double>::infinity());
    chosen.push_back(first);
    while (chosen.size() < std::min(count, points.size())) {
        size_t next = 0;
        double far = -1;
        for (size_t i = 0; i < points.size(); ++i) {
            dist[i] = std::min(dist[i], Length(points[i] - points[chosen.back()]));
            if (dist[i] > far) {
                far = dist[i];
                next = i;
            }
        }
        chosen.push_back(next);
    }
    return chosen;
}

bool IsBackLit(const Vec3d& camera, const Vec3d& light, const Vec3d& center, double degrees) {
    double c = Dot(Normalize(camera - center), Normalize(light - center));
    return c < std::cos(degrees * kPi / 180.0);
}

namespace {

// `count` indices spread evenly over [0, n), none at 0 (the first camera and light stay training).
std::vector<size_t> SpreadIndices(size_t n, size_t count) {
    std::vector<size_t> out;
    for (size_t k = 0; k < count; ++k) out.push_back(1 + (k * (n - 1)) / count);
    return out;
}

}  // namespace

StatusOr<Rig> BuildRig(const RigConfig& config, const Vec3d& center, double radius,
                       const std::filesystem::path& data_dir) {
    if (!(radius > 0)) return absl::InvalidArgumentError("rig: the hair has no extent");
    Rig rig;
    rig.center = center;
    rig.radius = radius;
    // Cameras: shared out over the rings, azimuths staggered between rings.
    double distance = config.camera_distance * radius;
    double fov = 2 * std::atan(config.framing * radius / distance) * 180 / kPi;
    size_t rings = config.ring_elevations_degrees.size();
    for (int i = 0; i < config.cameras; ++i) {
        size_t ring = size_t(i) % rings;
        int on_ring = (config.cameras - int(ring) + int(rings) - 1) / int(rings);
        int k = i / int(rings);
        double azimuth = 2 * kPi * (k + 0.5 * double(ring) / rings) / on_ring;
        double elevation = config.ring_elevations_degrees[ring] * kPi / 180;
        Vec3d dir(std::cos(elevation) * std::sin(azimuth), std::sin(elevation),
                  std::cos(elevation) * std::cos(azimuth));
        rig.cameras.push_back(capture::Camera::LookAt(StrCat("cam", i < 10 ? "0" : "", i), config.width, config.height,
                                                      center + dir * distance, center, {0, 1, 0}, fov));
    }
    // Lights.
    std::vector<Vec3d> dome;
    if (config.light_layout == "lightstage") {
        std::filesystem::path file = config.light_stage_file;
        if (file.is_relative()) file = data_dir / file;
        GROOMLIGHT_ASSIGN_OR_RETURN(dome, capture::ReadLightStagePositions(file));
    } else {
        dome = FibonacciSphere(config.lights);
    }
    if (size_t(config.lights) > dome.size())
        return absl::InvalidArgumentError(
            StrCat("rig/lights: ", config.lights, " requested, the layout has ", dome.size()));
    // Start above the front; the rest spread as far apart as the dome allows.
    std::vector<size_t> pick = FarthestPointSubset(dome, size_t(config.lights), Normalize(Vec3d(0, 1, 1)));
    double intensity = config.irradiance * config.dome_radius * config.dome_radius;
    for (size_t k = 0; k < pick.size(); ++k) {
        Vec3d p = center + Normalize(dome[pick[k]]) * config.dome_radius;
        std::string id = StrCat("L", k < 100 ? "0" : "", k < 10 ? "0" : "", k);
        rig.lights.push_back({id, p, Vec3d(intensity, intensity, intensity)});
    }
    rig.test_cameras = SpreadIndices(rig.cameras.size(), size_t(config.test_cameras));
    rig.test_lights = SpreadIndices(rig.lights.size(), size_t(config.test_lights));
    return rig;
}

}  // namespace groomlight::synth
