// Configuration of a synthetic OLAT capture: the rig, the truth appearance, the imperfections of
// the reference data, the render budget. Presets give named starting points; any field can be
// overridden by its JSON path ("appearance/glint_fraction=0"). The whole configuration is
// written to truth/truth.json, so every capture says exactly how it was made.
#pragma once

#include <string>
#include <vector>

#include "core/base/status.h"

namespace groomlight::synth {

struct RigConfig {
    int cameras = 4;
    std::vector<double> ring_elevations_degrees{10.0};  ///< cameras are shared out over the rings
    int width = 64, height = 64;
    double camera_distance = 3.0;  ///< in bounding-sphere radii of the hair
    double framing = 1.05;  ///< field of view covers this many bounding radii
    int lights = 8;
    std::string light_layout = "lightstage";  ///< "lightstage" (light_stage_file) or "fibonacci"
    std::string light_stage_file = "lightstage/openillumination_142_lights.json";  ///< under the data folder
    double dome_radius = 1.5;  ///< metres from the hair centre
    double irradiance = 4.0;  ///< W/m^2 of each light at the hair centre (sets intensity)
    double back_lit_degrees = 150;  ///< camera-centre-light angle beyond which a frame is back-lit
    int test_cameras = 1, test_lights = 2;
};

struct AppearanceConfig {
    double eumelanin = 1.3, pheomelanin = 0.2;  ///< at the root, mean over wisps
    double beta_m = 0.3, beta_n = 0.3, alpha_degrees = 2.0, eta = 1.55;
    double tip_lightening = 0.3;  ///< melanin at the tip = (1 - this) x at the root
    double wisp_strands = 20;  ///< mean strands per wisp (clusters of neighbouring roots)
    double wisp_sigma = 0.2;  ///< log-normal spread of melanin between wisps
    double odd_fraction = 0.05;  ///< strands of another colour
    double odd_eumelanin = 0.15, odd_pheomelanin = 0.05;
    double roughness_sigma = 0.08;  ///< log-normal per-strand spread of beta_m and beta_n
    double glint_fraction = 0.1;  ///< strands with a sheen lobe outside the Chiang model
    double glint_strength = 1.5, glint_width_degrees = 4.0;
    /// Every strand's broad white scattering lobe (TruthEffects::haze_strength): the
    /// smooth unmodelled part that stage 2 exists for, where the sheen above is a part that no
    /// degree-3 residual can reach.
    double haze_strength = 0.1, haze_width_degrees = 90.0;
};

struct ImperfectionConfig {
    double tangent_degrees = 3.0;  ///< RMS tangent change of the written strands
    double tangent_wavelength = 0.1;  ///< metres along the strand
    double tangent_coherence = 0.1;  ///< metres across the scalp over which strands share the error
    double light_position_error = 0.01;  ///< metres, standard deviation per axis
    double light_intensity_error = 0.03;  ///< relative standard deviation per channel
    double exposure = 1.0;
    double photons_per_unit = 4000;  ///< shot noise: variance = value / photons_per_unit (0 = none)
    double read_noise = 0.002;  ///< standard deviation in image units
};

struct RenderBudget {
    int train_spp = 32;  ///< training frames (then sensor noise)
    int truth_spp = 256;  ///< each of the two independent renders of a held-out frame
    int bounces = 6, rr_depth = 4;
};

struct SynthConfig {
    std::string preset = "custom";
    std::string strands;  ///< strand file, relative to the data folder unless absolute
    std::string head;  ///< head mesh, "" = none
    std::vector<double> head_albedo{0.35, 0.25, 0.2};  ///< the truth head's linear Lambertian albedo
    bool declare_head_albedo = true;  ///< false: the manifest leaves it for stage 1 to fit
    /// true: the truth head's albedo varies over the mesh's UVs (head_albedo times a smooth pattern
    /// between 0.5 and 1), declared as head_albedo.exr; the mesh must have texture coordinates.
    bool head_albedo_texture = false;
    double scale_to_meters = 1.0;  ///< of both the strands and the head
    double radius = 4.0e-5;  ///< fibre radius, metres
    int max_strands = 0;  ///< sub-sample to this many (0 = all)
    uint64_t seed = 1;
    RigConfig rig;
    AppearanceConfig appearance;
    ImperfectionConfig imperfection;
    RenderBudget render;
};

/// The named presets: tiny, small, demo, blond, dark.
std::vector<std::string> PresetNames();
StatusOr<SynthConfig> Preset(const std::string& name);

std::string SynthConfigToJson(const SynthConfig& config);
/// Parses a full or partial configuration over `base`; unknown keys are errors naming them.
StatusOr<SynthConfig> SynthConfigFromJson(const std::string& json_text, const SynthConfig& base);
/// Applies "path=value" (path with '/' or '.', value as JSON, or a bare string).
StatusOr<SynthConfig> ApplyOverride(const SynthConfig& config, const std::string& assignment);
/// Range checks, each error naming the field.
Status ValidateSynthConfig(const SynthConfig& config);

}  // namespace groomlight::synth
