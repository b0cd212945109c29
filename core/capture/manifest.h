// The capture manifest `capture.json` ("groomlight.capture/1", DESIGN.md 3.1): cameras, point
// lights, frames (one light per frame), reference strands, optional head, splits.
//
// Validation reports every problem at once, each with the JSON pointer of the field
// ("/frames/12/image: file not found"). Unknown keys are errors except under "extra".
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/camera.h"
#include "core/capture/image_io.h"

namespace groomlight::capture {

inline constexpr const char* kCaptureFormat = "groomlight.capture/1";
inline constexpr double kDefaultHairRadius = 4.0e-5;  // metres, the paper's value

struct PointLight {
    std::string id;
    Vec3d position;  ///< metres, world space
    Vec3d intensity;  ///< radiant intensity (RGB); irradiance at distance d is I / d^2
};

struct Frame {
    size_t camera = 0;  ///< index into Capture::cameras
    size_t light = 0;  ///< index into Capture::lights
    std::string image;  ///< relative to the capture directory
    std::string mask;  ///< relative; empty when none
    double exposure = 1.0;
    bool back_lit = false;  ///< "extra": {"back_lit": true}: the light is behind the hair (fits skip it)
};

struct HairReference {
    std::string strands;  ///< relative path of the strand file
    double scale_to_meters = 1.0;
    double radius = kDefaultHairRadius;
    /// The curve through each strand's points: "linear", "bspline" or "catmull_rom" (through the
    /// points with smooth tangents, as pbrt scenes converted from polylines are).
    std::string curve_basis = "catmull_rom";
};

struct HeadReference {
    std::string mesh;
    double scale_to_meters = 1.0;
    /// The head's linear Lambertian albedo (RGB in [0, 1]) when the manifest states it.
    std::optional<Vec3d> albedo;
    /// Or an image of it over the mesh's texture coordinates (linear RGB in [0, 1]); "" = none.
    std::string albedo_texture;
    bool albedo_stated() const { return albedo || !albedo_texture.empty(); }
};

struct Image;
/// What is wrong with `image` as the head's albedo texture ("" = nothing): it needs a mesh with
/// texture coordinates, 3 or 4 channels, and finite values in [0, 1].
std::string HeadTextureProblem(const Image& image, bool mesh_has_uvs);

struct Splits {
    std::vector<std::string> test_cameras;
    std::vector<std::string> test_lights;
};

struct Capture {
    std::filesystem::path directory;
    std::string units = "meters";
    std::vector<Camera> cameras;
    std::vector<PointLight> lights;
    std::vector<Frame> frames;
    HairReference hair;
    std::optional<HeadReference> head;
    Splits splits;
    std::string extra_json;  ///< the "extra" object, serialised; kept verbatim

    std::filesystem::path Resolve(const std::string& relative) const { return directory / relative; }
    bool IsTestCamera(size_t camera) const;
    bool IsTestLight(size_t light) const;
};

struct ManifestIssue {
    std::string pointer;  ///< JSON pointer, "" for the whole document
    std::string message;
    std::string ToString() const { return pointer.empty() ? message : pointer + ": " + message; }
};

struct ManifestReport {
    std::vector<ManifestIssue> issues;
    bool ok() const { return issues.empty(); }
    void Add(std::string pointer, std::string message) { issues.push_back({std::move(pointer), std::move(message)}); }
    /// All issues, one per line, as an INVALID_ARGUMENT status (OK when there are none).
    Status ToStatus(const std::string& context) const;
};

struct ManifestOptions {
    bool check_files_exist = true;
};

/// Parses and validates `text` as a manifest of a capture in `directory`. Always fills `report`;
/// returns the capture only when the report is empty.
std::optional<Capture> ParseCaptureManifest(const std::string& text, const std::filesystem::path& directory,
                                            const ManifestOptions& options, ManifestReport& report);

/// Reads `directory/capture.json` and validates it; the error lists every issue. When
/// `report` is given, the structured issues are appended to it as well.
StatusOr<Capture> LoadCapture(const std::filesystem::path& directory, const ManifestOptions& options = {},
                              ManifestReport* report = nullptr);

/// Serialises a capture back to manifest JSON (pretty-printed).
std::string CaptureManifestToJson(const Capture& capture);

/// Writes `capture.directory/capture.json` atomically.
Status WriteCaptureManifest(const Capture& capture);

/// The files level of scene::ValidateCapture: every image and mask decodes and matches its camera's
/// size, the strands load and the head mesh loads. Adds issues with JSON pointers to `report`.
void CheckCaptureFiles(const Capture& capture, ManifestReport& report);

/// A frame's image, checked against its camera before anything reads its pixels: the camera's
/// size and 3 or 4 channels (RGB, RGBA). Errors name the field ("/frames/3/image") and the file.
StatusOr<Image> ReadFrameImage(const Capture& capture, size_t frame);

/// A frame's hair mask, checked to have its camera's size; an error when the frame has none.
StatusOr<Image> ReadFrameMask(const Capture& capture, size_t frame);

}  // namespace groomlight::capture
