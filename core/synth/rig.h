// The light-stage rig of a synthetic capture: cameras on rings around the hair looking at its
// centre, point lights on a dome (a real stage's layout, or a Fibonacci dome), the held-out
// split and the back-lit frames.
#pragma once

#include <filesystem>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/camera.h"
#include "core/capture/manifest.h"
#include "core/synth/synth_config.h"

namespace groomlight::synth {

struct Rig {
    Vec3d center;  ///< hair bounding-sphere centre
    double radius = 0;  ///< its radius
    std::vector<capture::Camera> cameras;
    std::vector<capture::PointLight> lights;  ///< true positions and intensities
    std::vector<size_t> test_cameras, test_lights;
};

/// `data_dir` resolves a relative light-stage file.
StatusOr<Rig> BuildRig(const RigConfig& config, const Vec3d& center, double radius,
                       const std::filesystem::path& data_dir);

/// N points on the unit sphere, evenly spread (golden-angle spiral).
std::vector<Vec3d> FibonacciSphere(int n);

/// Greedy farthest-point choice of `count` of `points` (first: the one nearest `start_dir`).
std::vector<size_t> FarthestPointSubset(const std::vector<Vec3d>& points, size_t count, const Vec3d& start_dir);

/// A frame is back-lit when the light sits behind the hair as the camera sees it: the angle at
/// the hair centre between camera and light exceeds `degrees`.
bool IsBackLit(const Vec3d& camera, const Vec3d& light, const Vec3d& center, double degrees);

}  // namespace groomlight::synth
