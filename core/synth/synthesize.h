// Writes a synthetic OLAT capture: the capture directory of DESIGN.md 3.1 (what a lab would
// send: noisy training images, reference strands with tangent error, lights with calibration
// error, masks, head) plus truth/ (what the fitting code never reads: the configuration, the
// true lights, the unperturbed strands, the truth appearance, noise-free images and the noise
// floor of the held-out truth).
//
// Held-out frames (test cameras, test lights) are rendered twice with independent seeds at
// render.truth_spp and averaged, without sensor noise; the pair's PSNR inside the mask gives the
// floor that every held-out metric must be read against. Training frames get render.train_spp
// and the configured sensor noise.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/capture/manifest.h"
#include "core/geometry/strands.h"
#include "core/synth/synth_config.h"
#include "core/synth/truth_appearance.h"

namespace groomlight::synth {

inline constexpr const char* kTruthFormat = "groomlight.synth-truth/1";

struct FrameFloor {
    std::string camera, light;
    double pair_psnr_db = 0;  ///< PSNR between the two independent renders, in the mask
    double floor_psnr_db = 0;  ///< estimated PSNR of their average against the noise-free image
};

struct SynthReport {
    double seconds = 0, render_seconds = 0;
    uint64_t bytes = 0;  ///< capture directory size, truth included
    size_t strands = 0, points = 0, cameras = 0, lights = 0;
    size_t frames = 0, test_frames = 0, back_lit_frames = 0;
    double tangent_degrees_measured = 0;  ///< mean segment angle, written vs truth strands
    std::vector<FrameFloor> floors;
    double floor_median_db = 0, floor_min_db = 0;
};

struct SynthControl {
    std::function<void(const std::string& message)> progress;
    /// The rendering's share done, 0 to 1, as rows finish (from worker threads, serialised here).
    std::function<void(double fraction)> fraction;
    const std::atomic<bool>* cancel = nullptr;
    bool overwrite = false;  ///< replace an existing non-empty output directory
};

/// `data_dir` resolves relative strand, head and light-stage paths. The capture is assembled in
/// a sibling temporary directory and renamed into place at the end, so a failed or cancelled run
/// leaves nothing half-written under `out_dir`.
StatusOr<SynthReport> Synthesize(const SynthConfig& config, const std::filesystem::path& out_dir,
                                 const std::filesystem::path& data_dir, const SynthControl& control = {});

/// The preset's capture in `dir`, synthesised only when `dir` holds no capture made from this
/// preset's current configuration (truth/truth.json's "config"): tests and benchmarks share one
/// capture per run this way, and never measure a capture of an older truth.
Status EnsurePresetCapture(const std::string& preset, const std::filesystem::path& dir,
                           const std::filesystem::path& data_dir);

/// Everything under truth/, read back.
struct SynthTruth {
    SynthConfig config;
    std::vector<capture::PointLight> lights;  ///< true positions and intensities
    geometry::StrandSet strands;  ///< unperturbed, metres
    Vec3d hair_center;  ///< the rig's centre
    TruthAppearance appearance;  ///< with the global parameters of config.appearance
    std::vector<FrameFloor> floors;
    double floor_median_db = 0;
};
StatusOr<SynthTruth> ReadSynthTruth(const std::filesystem::path& capture_dir);

}  // namespace groomlight::synth
