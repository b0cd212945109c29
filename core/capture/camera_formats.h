// Cameras and lights as labs hold them: nerfstudio `transforms.json`, COLMAP sparse models (text
// and binary `cameras` + `images`) and OLAT light tables (JSON or CSV). Each reader converts to
// the manifest's convention (camera.h: world_to_camera, x right / y down / z forward, pixel
// centres at integers); each writer converts back, so a round trip keeps the cameras.
//
// Conventions converted:
// - COLMAP stores world-to-camera (quaternion w x y z, translation) in our axes, and puts the
//   centre of the top-left pixel at (0.5, 0.5): cx = cx_colmap - 0.5. Models PINHOLE,
//   SIMPLE_PINHOLE, SIMPLE_RADIAL, RADIAL and OPENCV are read; PINHOLE or OPENCV are written.
// - nerfstudio stores camera-to-world in OpenGL axes (y up, z back) and pixel edges at integers
//   (cx = cx_ns - 0.5); intrinsics at the top level or per frame; camera_model PINHOLE or OPENCV.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/capture/camera.h"
#include "core/capture/manifest.h"

namespace groomlight::capture {

/// Cameras named by their image's file name without folder and extension.
StatusOr<std::vector<Camera>> ReadNerfstudio(const std::filesystem::path& transforms_json);
Status WriteNerfstudio(const std::vector<Camera>& cameras, const std::filesystem::path& transforms_json);

/// `dir` holds cameras.bin + images.bin, or cameras.txt + images.txt (binary first).
StatusOr<std::vector<Camera>> ReadColmap(const std::filesystem::path& dir);
Status WriteColmapText(const std::vector<Camera>& cameras, const std::filesystem::path& dir);
Status WriteColmapBinary(const std::vector<Camera>& cameras, const std::filesystem::path& dir);

/// `transforms.json` (nerfstudio) or a COLMAP folder, by what `path` is.
StatusOr<std::vector<Camera>> ReadCameras(const std::filesystem::path& path);

/// A light table: .json, either {"lights": [{"id", "position": [x,y,z], "intensity": [r,g,b]}]}
/// or a light-stage layout {"positions": [[x,y,z], ...]} (light_stage.h); or .csv with rows
/// `id,x,y,z[,r,g,b]` (a header row starting with "id" is skipped). Lights without an intensity
/// get `default_intensity`; lights without an id are L000, L001, ...
StatusOr<std::vector<PointLight>> ReadLightTable(const std::filesystem::path& path, const Vec3d& default_intensity);
Status WriteLightTableJson(const std::vector<PointLight>& lights, const std::filesystem::path& path);

}  // namespace groomlight::capture
