#include "core/synth/synth_config.h"

#include <algorithm>

#include <nlohmann/json.hpp>

#include "core/base/json_limits.h"
#include "core/base/strings.h"

namespace groomlight::synth {

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(RigConfig, cameras, ring_elevations_degrees, width, height,
                                                camera_distance, framing, lights, light_layout, light_stage_file,
                                                dome_radius, irradiance, back_lit_degrees, test_cameras, test_lights)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(AppearanceConfig, eumelanin, pheomelanin, beta_m, beta_n, alpha_degrees,
                                                eta, tip_lightening, wisp_strands, wisp_sigma, odd_fraction,
                                                odd_eumelanin, odd_pheomelanin, roughness_sigma, glint_fraction,
                                                glint_strength, glint_width_degrees, haze_strength, haze_width_degrees)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(ImperfectionConfig, tangent_degrees, tangent_wavelength,
                                                tangent_coherence, light_position_error, light_intensity_error,
                                                exposure, photons_per_unit, read_noise)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(RenderBudget, train_spp, truth_spp, bounces, rr_depth)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(SynthConfig, preset, strands, head, head_albedo, declare_head_albedo,
                                                head_albedo_texture, scale_to_meters, radius, max_strands, seed, rig,
                                                appearance, imperfection, render)

namespace {

using nlohmann::json;

// Every key of `patch` must exist in `schema` (the serialised defaults), recursively.
Status CheckKeys(const json& patch, const json& schema, const std::string& pointer) {
    if (!patch.is_object()) return Status();
    for (auto it = patch.begin(); it != patch.end(); ++it) {
        std::string child = pointer + "/" + it.key();
        if (!schema.contains(it.key())) return absl::InvalidArgumentError(StrCat("synth config: unknown key ", child));
        const json& s = schema[it.key()];
        if (s.is_object()) {
            if (!it->is_object())
                return absl::InvalidArgumentError(StrCat("synth config: ", child, " must be an object"));
            GROOMLIGHT_RETURN_IF_ERROR(CheckKeys(*it, s, child));
        } else if (s.is_number() != it->is_number() || s.is_string() != it->is_string() ||
                   s.is_array() != it->is_array()) {
            return absl::InvalidArgumentError(StrCat("synth config: ", child, " has the wrong type (expected ",
                                                     s.type_name(), ", got ", it->type_name(), ")"));
        }
    }
    return Status();
}

SynthConfig SmallBase() {
    SynthConfig c;
    c.strands = "sintel/sintel_hair_16pt.tfx";
    c.head = "sintel/head.obj";
    c.radius = 1.0e-4;
    c.max_strands = 3000;
    c.rig.cameras = 8;
    c.rig.ring_elevations_degrees = {0.0, 35.0};
    c.rig.width = c.rig.height = 96;
    c.rig.lights = 24;
    c.rig.test_cameras = 2;
    c.rig.test_lights = 4;
    c.render = {32, 256, 6, 4};
    return c;
}

}  // namespace

std::vector<std::string> PresetNames() { return {"tiny", "small", "demo", "blond", "dark"}; }

StatusOr<SynthConfig> Preset(const std::string& name) {
    SynthConfig c;
    if (name == "tiny") {
        // All 228 strands of sintel_lite (centimetres), thick fibres so that 64x64 sees them.
        c.strands = "sintel_lite/sintel_lite_hair.tfx";
        c.head = "sintel_lite/head.obj";
        c.scale_to_meters = 0.01;
        c.radius = 3.0e-4;
        c.render = {16, 128, 4, 3};
    } else if (name == "small") {
        c = SmallBase();
    } else if (name == "demo") {
        c = SmallBase();
        c.max_strands = 0;
        c.radius = 6.0e-5;
        c.rig.cameras = 16;
        c.rig.ring_elevations_degrees = {-10.0, 20.0, 50.0};
        c.rig.width = c.rig.height = 128;
        c.rig.lights = 32;
        c.rig.test_cameras = 3;
        c.render = {32, 256, 8, 5};
    } else if (name == "blond") {
        // Light hair scatters far: more bounces (reference/gaussians_diffrender.md, albedo table).
        c = SmallBase();
        c.appearance.eumelanin = 0.25;
        c.appearance.pheomelanin = 0.15;
        c.appearance.odd_eumelanin = 1.5;
        c.appearance.odd_pheomelanin = 0.3;
        c.render.bounces = 16;
        c.render.rr_depth = 8;
    } else if (name == "dark") {
        c = SmallBase();
        c.appearance.eumelanin = 6.0;
        c.appearance.pheomelanin = 0.5;
        c.appearance.odd_eumelanin = 0.6;
        c.render.bounces = 4;
        c.render.rr_depth = 3;
    } else {
        return absl::InvalidArgumentError(
            StrCat("unknown preset '", name, "' (known: tiny, small, demo, blond, dark)"));
    }
    c.preset = name;
    return c;
}

std::string SynthConfigToJson(const SynthConfig& config) { return json(config).dump(2); }

StatusOr<SynthConfig> SynthConfigFromJson(const std::string& json_text, const SynthConfig& base) {
    GROOMLIGHT_RETURN_IF_ERROR(CheckJsonNesting(json_text, "synth config"));
    json patch = json::parse(json_text, nullptr, false);
    if (patch.is_discarded() || !patch.is_object())
        return absl::InvalidArgumentError("synth config: not a JSON object");
    json full = base;
    GROOMLIGHT_RETURN_IF_ERROR(CheckKeys(patch, full, ""));
    full.merge_patch(patch);
    try {
        return full.get<SynthConfig>();
    } catch (const json::exception& e) { return absl::InvalidArgumentError(StrCat("synth config: ", e.what())); }
}

StatusOr<SynthConfig> ApplyOverride(const SynthConfig& config, const std::string& assignment) {
    size_t eq = assignment.find('=');
    if (eq == std::string::npos || eq == 0)
        return absl::InvalidArgumentError(StrCat("override '", assignment, "': expected PATH=VALUE"));
    std::string path = assignment.substr(0, eq), text = assignment.substr(eq + 1);
    for (char& ch : path)
        if (ch == '.') ch = '/';
    if (path[0] != '/') path = "/" + path;
    GROOMLIGHT_RETURN_IF_ERROR(CheckJsonNesting(text, StrCat("override '", assignment, "'")));
    json value = json::parse(text, nullptr, false);
    if (value.is_discarded()) value = text;  // a bare string
    json patch;
    try {
        patch[json::json_pointer(path)] = value;
    } catch (const json::exception& e) {
        return absl::InvalidArgumentError(StrCat("override '", assignment, "': ", e.what()));
    }
    auto out = SynthConfigFromJson(patch.dump(), config);
    if (!out.ok()) return Annotate(out.status(), StrCat("override '", assignment, "'"));
    return out;
}

Status ValidateSynthConfig(const SynthConfig& c) {
    auto fail = [](const char* field, const std::string& why) {
        return absl::InvalidArgumentError(StrCat("synth config: ", field, " ", why));
    };
    if (c.strands.empty()) return fail("strands", "is empty");
    if (!(c.scale_to_meters > 0)) return fail("scale_to_meters", "must be positive");
    if (!(c.radius > 0)) return fail("radius", "must be positive");
    if (c.rig.cameras < 1) return fail("rig/cameras", "must be >= 1");
    if (c.rig.ring_elevations_degrees.empty()) return fail("rig/ring_elevations_degrees", "is empty");
    if (c.rig.width < 8 || c.rig.height < 8) return fail("rig/width", "and rig/height must be >= 8");
    if (c.rig.lights < 1) return fail("rig/lights", "must be >= 1");
    if (c.rig.light_layout != "lightstage" && c.rig.light_layout != "fibonacci")
        return fail("rig/light_layout", "must be \"lightstage\" or \"fibonacci\"");
    if (!(c.rig.camera_distance > 1)) return fail("rig/camera_distance", "must be > 1 (bounding radii)");
    if (!(c.rig.dome_radius > 0) || !(c.rig.irradiance > 0))
        return fail("rig/dome_radius", "and rig/irradiance must be positive");
    if (c.rig.test_cameras < 0 || c.rig.test_cameras >= c.rig.cameras)
        return fail("rig/test_cameras", "must leave at least one training camera");
    if (c.rig.test_lights < 0 || c.rig.test_lights >= c.rig.lights)
        return fail("rig/test_lights", "must leave at least one training light");
    if (c.head_albedo.size() != 3 ||
        std::any_of(c.head_albedo.begin(), c.head_albedo.end(), [](double v) { return !(v >= 0 && v <= 1); }))
        return fail("head_albedo", "must be 3 values in [0, 1] (linear Lambertian)");
    const AppearanceConfig& a = c.appearance;
    if (a.eumelanin < 0 || a.pheomelanin < 0 || a.odd_eumelanin < 0 || a.odd_pheomelanin < 0)
        return fail("appearance", "melanin concentrations must be >= 0");
    if (!(a.beta_m > 0 && a.beta_m <= 1) || !(a.beta_n > 0 && a.beta_n <= 1))
        return fail("appearance/beta_m", "and beta_n must be in (0, 1]");
    if (!(a.eta >= 1)) return fail("appearance/eta", "must be >= 1");
    if (a.tip_lightening < 0 || a.tip_lightening > 1) return fail("appearance/tip_lightening", "must be in [0, 1]");
    if (!(a.wisp_strands >= 1)) return fail("appearance/wisp_strands", "must be >= 1");
    if (a.odd_fraction < 0 || a.odd_fraction > 1 || a.glint_fraction < 0 || a.glint_fraction > 1)
        return fail("appearance/odd_fraction", "and glint_fraction must be in [0, 1]");
    if (a.wisp_sigma < 0 || a.roughness_sigma < 0 || a.glint_strength < 0 || !(a.glint_width_degrees > 0))
        return fail("appearance", "spreads and glint strength must be >= 0, glint width > 0");
    if (a.haze_strength < 0 || !(a.haze_width_degrees > 0))
        return fail("appearance/haze_strength", "must be >= 0 and haze_width_degrees > 0");
    const ImperfectionConfig& im = c.imperfection;
    if (im.tangent_degrees < 0 || im.tangent_degrees > 30)
        return fail("imperfection/tangent_degrees", "must be in [0, 30]");
    if (!(im.tangent_wavelength > 0)) return fail("imperfection/tangent_wavelength", "must be positive");
    if (!(im.tangent_coherence > 0)) return fail("imperfection/tangent_coherence", "must be positive");
    if (im.light_position_error < 0 || im.light_intensity_error < 0 || im.photons_per_unit < 0 || im.read_noise < 0)
        return fail("imperfection", "errors and noise levels must be >= 0");
    if (!(im.exposure > 0)) return fail("imperfection/exposure", "must be positive");
    if (c.render.train_spp < 1 || c.render.truth_spp < 1 || c.render.bounces < 1)
        return fail("render", "spp and bounces must be >= 1");
    return Status();
}

}  // namespace groomlight::synth
