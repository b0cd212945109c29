#include "core/synth/synthesize.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/rng.h"
#include "core/base/strings.h"
#include "core/metrics/metrics.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/strand_io.h"
#include "core/render/hair_scene.h"
#include "core/render/path_tracer.h"
#include "core/synth/hair_mask.h"
#include "core/synth/imperfection.h"
#include "core/synth/rig.h"
#include "core/scene/frame_split.h"

namespace groomlight::synth {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

fs::path ResolveData(const std::string& path, const fs::path& data_dir) {
    fs::path p = path;
    return p.is_relative() ? data_dir / p : p;
}

uint64_t DirectoryBytes(const fs::path& dir) {
    uint64_t total = 0;
    for (const auto& entry : fs::recursive_directory_iterator(dir))
        if (entry.is_regular_file()) total += entry.file_size();
    return total;
}

capture::Image Rgb(const capture::Image& rgba) {
    capture::Image out(rgba.width, rgba.height, 3);
    for (size_t i = 0, n = size_t(rgba.width) * rgba.height; i < n; ++i)
        for (size_t c = 0; c < 3; ++c) out.pixels[3 * i + c] = rgba.pixels[size_t(rgba.channels) * i + c];
    return out;
}

void ScaleImage(capture::Image& image, float factor) { for (float& v : image.pixels) v *= factor; }

json LightsJson(const std::vector<capture::PointLight>& lights) {
    json out = json::array();
    for (const auto& l : lights)
        out.push_back({{"id", l.id},
                       {"position", {l.position.x, l.position.y, l.position.z}},
                       {"intensity", {l.intensity.x, l.intensity.y, l.intensity.z}}});
    return out;
}

// A grid of tiles (cameras down, lights across), for a quick look at a capture.
capture::Image ContactSheet(const std::vector<std::vector<const capture::Image*>>& rows) {
    const int gap = 2;
    int tw = rows[0][0]->width, th = rows[0][0]->height;
    int cols = 0;
    for (const auto& r : rows) cols = std::max(cols, int(r.size()));
    capture::Image sheet(cols * (tw + gap) + gap, int(rows.size()) * (th + gap) + gap, 3);
    for (float& v : sheet.pixels) v = 0.02f;
    for (size_t r = 0; r < rows.size(); ++r)
        for (size_t c = 0; c < rows[r].size(); ++c)
            for (int y = 0; y < th; ++y)
                for (int x = 0; x < tw; ++x)
                    for (int k = 0; k < 3; ++k)
                        sheet.at(gap + int(c) * (tw + gap) + x, gap + int(r) * (th + gap) + y, k) = rows[r][c]->at(x, y, k);
    return sheet;
}

}  // namespace

Status EnsurePresetCapture(const std::string& preset, const fs::path& dir, const fs::path& data_dir) {
    GROOMLIGHT_ASSIGN_OR_RETURN(SynthConfig config, Preset(preset));
    // Kept only when it was made from this very preset: a capture from an older truth (a preset
    // that has changed since) is made again rather than measured as if it were current; so is one
    // made before synth kept the truth's render pair (the evaluation's truth floor).
    if (fs::exists(dir / "capture.json") && fs::exists(dir / "truth/pair_a")) {
        auto bytes = ReadFileBytes(dir / "truth/truth.json");
        if (bytes.ok()) {
            json doc = json::parse(bytes->begin(), bytes->end(), nullptr, false);
            if (doc.is_object() && doc.contains("config") && doc["config"] == json::parse(SynthConfigToJson(config)))
                return Status();
        }
    }
    SynthControl control;
    control.overwrite = true;
    return Synthesize(config, dir, data_dir, control).status();
}

StatusOr<SynthReport> Synthesize(const SynthConfig& config, const fs::path& out_dir, const fs::path& data_dir,
                                 const SynthControl& control) {
    GROOMLIGHT_RETURN_IF_ERROR(ValidateSynthConfig(config));
    auto t0 = std::chrono::steady_clock::now();
    auto say = [&](const std::string& m) { if (control.progress) control.progress(m); };
    auto cancelled = [&] { return control.cancel && control.cancel->load(); };
    std::error_code ec;
    if (fs::exists(out_dir, ec) && !fs::is_empty(out_dir, ec) && !control.overwrite)
        return absl::AlreadyExistsError(StrCat("synth: output directory '", out_dir.string(),
                                               "' is not empty (pass --overwrite to replace it)"));

    // Geometry, in metres.
    GROOMLIGHT_ASSIGN_OR_RETURN(geometry::StrandSet loaded, geometry::ReadStrands(ResolveData(config.strands, data_dir)));
    loaded.scale_to_meters = config.scale_to_meters;
    geometry::ConvertToMeters(loaded);
    geometry::StrandSet truth_strands =
        config.max_strands > 0 ? geometry::SubsampleStrands(loaded, size_t(config.max_strands), HashCombine(config.seed, 1))
                               : loaded;
    std::optional<geometry::HeadMesh> head;
    if (!config.head.empty()) {
        GROOMLIGHT_ASSIGN_OR_RETURN(head, geometry::ReadHeadMesh(ResolveData(config.head, data_dir)));
        head->Scale(float(config.scale_to_meters));
    }
    geometry::StrandStats stats = geometry::ComputeStats(truth_strands);
    Vec3d center = (Vec3d(stats.bbox_min) + Vec3d(stats.bbox_max)) * 0.5;
    double radius = 0.5 * Length(Vec3d(stats.bbox_max) - Vec3d(stats.bbox_min));
    GROOMLIGHT_ASSIGN_OR_RETURN(Rig rig, BuildRig(config.rig, center, radius, data_dir));

    // Truth and its imperfect copy.
    TruthAppearance truth = BuildTruthAppearance(truth_strands, config.appearance, config.seed);
    const render::HairMaterial truth_material = truth.RenderMaterial();
    const ImperfectionConfig& imp = config.imperfection;
    geometry::StrandSet written_strands = PerturbStrandTangents(truth_strands, imp.tangent_degrees,
                                                                imp.tangent_wavelength, HashCombine(config.seed, 2),
                                                                imp.tangent_coherence);
    std::vector<capture::PointLight> written_lights = PerturbLights(
        rig.lights, imp.light_position_error, imp.light_intensity_error, HashCombine(config.seed, 3));

    render::SceneOptions scene_options;
    scene_options.default_radius = float(config.radius);
    GROOMLIGHT_ASSIGN_OR_RETURN(auto scene, render::HairScene::Create(truth_strands, head ? &*head : nullptr, scene_options));
    std::unique_ptr<render::HairScene> head_scene;
    if (head) {
        GROOMLIGHT_ASSIGN_OR_RETURN(head_scene, render::HairScene::Create(geometry::StrandSet{}, &*head));
    }

    // Assemble in a temporary sibling, rename at the end.
    fs::path final_dir = fs::absolute(out_dir);
    fs::path tmp = final_dir.parent_path() / (final_dir.filename().string() + ".partial");
    fs::remove_all(tmp, ec);
    for (const char* sub : {"images", "masks", "truth/images", "truth/pair_a", "truth/pair_b", "preview"}) {
        fs::create_directories(tmp / sub, ec);
        if (ec) return absl::PermissionDeniedError(StrCat("synth: cannot create '", (tmp / sub).string(), "': ", ec.message()));
    }
    struct Cleanup {
        fs::path dir;
        bool keep = false;
        ~Cleanup() { if (!keep) { std::error_code e; fs::remove_all(dir, e); } }
    } cleanup{tmp};

    capture::Capture cap;
    cap.directory = tmp;
    cap.cameras = rig.cameras;
    cap.lights = written_lights;
    cap.hair = {"hair.hair", 1.0, config.radius};
    if (head) cap.head = capture::HeadReference{"head.obj", 1.0};
    for (size_t c : rig.test_cameras) cap.splits.test_cameras.push_back(rig.cameras[c].id);
    for (size_t l : rig.test_lights) cap.splits.test_lights.push_back(rig.lights[l].id);

    SynthReport report;
    report.strands = truth_strands.num_strands();
    report.points = truth_strands.num_points();
    report.cameras = rig.cameras.size();
    report.lights = rig.lights.size();
    report.tangent_degrees_measured = MeanSegmentAngleDegrees(truth_strands, written_strands);

    SensorNoise noise{imp.photons_per_unit, imp.read_noise};
    std::vector<std::vector<capture::Image>> sheet_images;  // a few training cameras' first lights
    auto render_start = std::chrono::steady_clock::now();
    render::RenderControl rcontrol;
    rcontrol.cancel = control.cancel;
    for (size_t ci = 0; ci < rig.cameras.size(); ++ci) {
        if (cancelled()) return absl::CancelledError("synth cancelled");
        const capture::Camera& cam = rig.cameras[ci];
        bool test_camera = cap.IsTestCamera(ci);
        std::vector<size_t> train, held;
        for (size_t li = 0; li < rig.lights.size(); ++li)
            (test_camera || cap.IsTestLight(li) ? held : train).push_back(li);
        auto lights_of = [&](const std::vector<size_t>& ids) {
            std::vector<capture::PointLight> out;
            for (size_t i : ids) out.push_back(rig.lights[i]);
            return out;
        };
        auto settings = [&](int spp, uint64_t stream) {
            render::RenderSettings s;
            s.spp = spp;
            s.max_bounces = config.render.bounces;
            s.rr_depth = config.render.rr_depth;
            s.seed = HashCombine(config.seed, 100 + 3 * ci + stream);
            return s;
        };
        auto cam_start = std::chrono::steady_clock::now();
        std::vector<capture::Image> train_images, held_a, held_b;
        if (!train.empty()) {
            GROOMLIGHT_ASSIGN_OR_RETURN(train_images, render::RenderOlat(*scene, truth_material, cam, lights_of(train),
                                                                         settings(config.render.train_spp, 0), nullptr, rcontrol));
        }
        if (!held.empty()) {
            GROOMLIGHT_ASSIGN_OR_RETURN(held_a, render::RenderOlat(*scene, truth_material, cam, lights_of(held),
                                                                   settings(config.render.truth_spp, 1), nullptr, rcontrol));
            GROOMLIGHT_ASSIGN_OR_RETURN(held_b, render::RenderOlat(*scene, truth_material, cam, lights_of(held),
                                                                   settings(config.render.truth_spp, 2), nullptr, rcontrol));
        }
        const capture::Image& coverage = train.empty() ? held_a[0] : train_images[0];
        capture::Image mask = RasterizeHairMask(truth_strands, head_scene.get(), cam, &coverage);
        std::string mask_name = StrCat("masks/", cam.id, ".png");
        GROOMLIGHT_RETURN_IF_ERROR(capture::WritePng(tmp / mask_name, mask, true));

        auto frame_name = [&](size_t li) { return StrCat(cam.id, "_", rig.lights[li].id, ".exr"); };
        auto add_frame = [&](size_t li, const capture::Image& observed, const capture::Image& clean) -> Status {
            std::string name = frame_name(li);
            capture::Frame f;
            f.camera = ci;
            f.light = li;
            f.image = "images/" + name;
            f.mask = mask_name;
            f.exposure = imp.exposure;
            f.back_lit = IsBackLit(cam.Position(), rig.lights[li].position, center, config.rig.back_lit_degrees);
            report.back_lit_frames += f.back_lit;
            cap.frames.push_back(f);
            GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(tmp / f.image, observed));
            return capture::WriteExr(tmp / "truth/images" / name, clean);
        };
        for (size_t k = 0; k < train.size(); ++k) {
            capture::Image clean = Rgb(train_images[k]);
            ScaleImage(clean, float(imp.exposure));
            capture::Image observed = clean;
            AddSensorNoise(observed, noise, HashCombine(config.seed, 1000000 + ci * 1000 + train[k]));
            GROOMLIGHT_RETURN_IF_ERROR(add_frame(train[k], observed, clean));
        }
        for (size_t k = 0; k < held.size(); ++k) {
            capture::Image a = Rgb(held_a[k]), b = Rgb(held_b[k]);
            ScaleImage(a, float(imp.exposure));
            ScaleImage(b, float(imp.exposure));
            FrameFloor floor{cam.id, rig.lights[held[k]].id};
            auto pair = metrics::CompareMasked(a, b, mask);
            if (pair.ok()) {
                floor.pair_psnr_db = pair->psnr_db;
                floor.floor_psnr_db = metrics::AveragedPairFloorDb(pair->psnr_db);
                report.floors.push_back(floor);
            }
            // The pair itself, for noise floors of any metric (groomlight eval).
            std::string name = frame_name(held[k]);
            GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(tmp / "truth/pair_a" / name, a, false));
            GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(tmp / "truth/pair_b" / name, b, false));
            capture::Image avg = a;
            for (size_t i = 0; i < avg.pixels.size(); ++i) avg.pixels[i] = 0.5f * (a.pixels[i] + b.pixels[i]);
            GROOMLIGHT_RETURN_IF_ERROR(add_frame(held[k], avg, avg));
        }
        if (!test_camera && sheet_images.size() < 4) {
            std::vector<capture::Image> row;
            for (size_t k = 0; k < std::min<size_t>(6, train_images.size()); ++k) {
                row.push_back(Rgb(train_images[k]));
                ScaleImage(row.back(), float(imp.exposure));
            }
            sheet_images.push_back(std::move(row));
        }
        say(StrCat("camera ", ci + 1, "/", rig.cameras.size(), " (", cam.id, test_camera ? ", held out" : "", "): ",
                   train.size(), " training + ", held.size(), " held-out frames in ",
                   std::round(Seconds(cam_start) * 10) / 10, " s"));
    }
    report.render_seconds = Seconds(render_start);
    report.frames = cap.frames.size();
    report.test_frames = scene::FrameSplit(cap).CountTest();
    if (!report.floors.empty()) {
        std::vector<double> v;
        for (const auto& f : report.floors) v.push_back(f.floor_psnr_db);
        std::sort(v.begin(), v.end());
        report.floor_median_db = v[v.size() / 2];
        report.floor_min_db = v.front();
    }

    // Reference data, truth and previews.
    GROOMLIGHT_RETURN_IF_ERROR(geometry::WriteStrands(written_strands, tmp / "hair.hair"));
    GROOMLIGHT_RETURN_IF_ERROR(geometry::WriteStrands(truth_strands, tmp / "truth/hair.hair"));
    if (head) GROOMLIGHT_RETURN_IF_ERROR(geometry::WriteHeadMeshObj(*head, tmp / "head.obj"));
    GROOMLIGHT_RETURN_IF_ERROR(WriteTruthAppearance(tmp / "truth/appearance.bin", truth));
    json synthetic = {{"generator", "groomlight synth"}, {"preset", config.preset}, {"seed", config.seed},
                      {"truth", "truth/ holds the truth; fitting must not read it"}};
    cap.extra_json = json{{"synthetic", synthetic}}.dump();
    GROOMLIGHT_RETURN_IF_ERROR(capture::WriteCaptureManifest(cap));
    if (!sheet_images.empty()) {
        std::vector<std::vector<const capture::Image*>> rows;
        for (const auto& r : sheet_images) {
            rows.emplace_back();
            for (const auto& im : r) rows.back().push_back(&im);
        }
        GROOMLIGHT_RETURN_IF_ERROR(capture::WritePng(tmp / "preview/contact_sheet.png", ContactSheet(rows)));
    }
    json floors = json::array();
    for (const auto& f : report.floors)
        floors.push_back({{"camera", f.camera}, {"light", f.light}, {"pair_psnr_db", f.pair_psnr_db},
                          {"floor_psnr_db", f.floor_psnr_db}});
    report.seconds = Seconds(t0);
    json truth_doc = {
        {"format", kTruthFormat},
        {"config", json::parse(SynthConfigToJson(config))},
        {"lights", LightsJson(rig.lights)},
        {"hair_center", {center.x, center.y, center.z}},
        {"hair_radius", radius},
        {"global", {{"sigma_a_mean", {truth.material.sigma_a.x, truth.material.sigma_a.y, truth.material.sigma_a.z}},
                    {"beta_m", config.appearance.beta_m}, {"beta_n", config.appearance.beta_n},
                    {"alpha_degrees", config.appearance.alpha_degrees}, {"eta", config.appearance.eta}}},
        {"tangent_degrees_measured", report.tangent_degrees_measured},
        {"noise_floor", {{"metric", "PSNR (peak 1) in the hair mask of (A+B)/2 vs the noise-free image, from "
                                    "two independent renders A and B at render.truth_spp"},
                         {"median_db", report.floor_median_db}, {"min_db", report.floor_min_db}, {"frames", floors}}},
        {"timing", {{"seconds", report.seconds}, {"render_seconds", report.render_seconds}}}};
    std::string truth_text = truth_doc.dump(1);
    GROOMLIGHT_RETURN_IF_ERROR(WriteFileBytesAtomically(tmp / "truth/truth.json", truth_text.data(), truth_text.size()));
    report.bytes = DirectoryBytes(tmp);

    if (fs::exists(final_dir, ec)) fs::remove_all(final_dir, ec);
    fs::rename(tmp, final_dir, ec);
    if (ec) return absl::InternalError(StrCat("synth: cannot move '", tmp.string(), "' to '", final_dir.string(), "': ", ec.message()));
    cleanup.keep = true;
    return report;
}

StatusOr<SynthTruth> ReadSynthTruth(const fs::path& capture_dir) {
    fs::path file = capture_dir / "truth/truth.json";
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(file));
    json doc = json::parse(bytes.begin(), bytes.end(), nullptr, false);
    if (doc.is_discarded() || doc.value("format", "") != kTruthFormat)
        return absl::InvalidArgumentError(StrCat(file.string(), ": not a ", kTruthFormat, " document"));
    SynthTruth t;
    try {
        GROOMLIGHT_ASSIGN_OR_RETURN(t.config, SynthConfigFromJson(doc.at("config").dump(), SynthConfig{}));
        for (const json& l : doc.at("lights")) {
            auto p = l.at("position"), i = l.at("intensity");
            t.lights.push_back({l.at("id").get<std::string>(), Vec3d(p[0], p[1], p[2]), Vec3d(i[0], i[1], i[2])});
        }
        for (const json& f : doc.at("noise_floor").at("frames"))
            t.floors.push_back({f.at("camera"), f.at("light"), f.at("pair_psnr_db"), f.at("floor_psnr_db")});
        t.floor_median_db = doc.at("noise_floor").at("median_db");
        const json& hc = doc.at("hair_center");
        t.hair_center = Vec3d(hc[0], hc[1], hc[2]);
    } catch (const json::exception& e) {
        return absl::InvalidArgumentError(StrCat(file.string(), ": ", e.what()));
    }
    GROOMLIGHT_ASSIGN_OR_RETURN(t.strands, geometry::ReadStrands(capture_dir / "truth/hair.hair"));
    GROOMLIGHT_ASSIGN_OR_RETURN(t.appearance, ReadTruthAppearance(capture_dir / "truth/appearance.bin"));
    SetTruthGlobals(t.config.appearance, t.appearance);  // appearance.bin holds the arrays only
    return t;
}

}  // namespace groomlight::synth
