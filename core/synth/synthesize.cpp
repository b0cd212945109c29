#include "core/synth/synthesize.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/rng.h"
#include "core/base/strings.h"
#include "core/bsdf/chiang_hair.h"
#include "core/metrics/metrics.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/strand_io.h"
#include "core/render/hair_scene.h"
#include "core/render/head_texture.h"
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

void ScaleImage(capture::Image& image, float factor) {
    for (float& v : image.pixels) v *= factor;
}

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
                        sheet.at(gap + int(c) * (tw + gap) + x, gap + int(r) * (th + gap) + y, k) =
                            rows[r][c]->at(x, y, k);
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

namespace {

// One synthetic capture, step by step: geometry and rig, the truth and its imperfect copy, the
// capture assembled in a temporary sibling (one camera at a time), the reference data, the
// truth folder and the previews, then the rename into place.
class Synthesizer {
public:
    Synthesizer(const SynthConfig& config, const fs::path& out_dir, const fs::path& data_dir,
                const SynthControl& control)
        : config_(config), out_dir_(out_dir), data_dir_(data_dir), control_(control),
          t0_(std::chrono::steady_clock::now()) {}

    StatusOr<SynthReport> Run() {
        GROOMLIGHT_RETURN_IF_ERROR(ValidateSynthConfig(config_));
        std::error_code ec;
        if (fs::exists(out_dir_, ec) && !fs::is_empty(out_dir_, ec) && !control_.overwrite)
            return absl::AlreadyExistsError(StrCat("synth: output directory '", out_dir_.string(),
                                                   "' is not empty (pass --overwrite to replace it)"));
        GROOMLIGHT_RETURN_IF_ERROR(LoadGeometry());
        GROOMLIGHT_RETURN_IF_ERROR(MakeTruth());
        GROOMLIGHT_RETURN_IF_ERROR(PrepareFolder());
        auto render_start = std::chrono::steady_clock::now();
        for (size_t ci = 0; ci < rig_.cameras.size(); ++ci) {
            if (control_.cancel && control_.cancel->load()) return absl::CancelledError("synth cancelled");
            GROOMLIGHT_RETURN_IF_ERROR(RenderCamera(ci));
        }
        report_.render_seconds = Seconds(render_start);
        Summarise();
        GROOMLIGHT_RETURN_IF_ERROR(WriteReferenceAndPreview());
        GROOMLIGHT_RETURN_IF_ERROR(WriteTruthDocument());
        return Publish();
    }

private:
    // Geometry in metres, and the rig around the hair.
    Status LoadGeometry() {
        GROOMLIGHT_ASSIGN_OR_RETURN(
            geometry::StrandSet loaded,
            geometry::ReadStrandsInMeters(ResolveData(config_.strands, data_dir_), config_.scale_to_meters));
        truth_strands_ = config_.max_strands > 0
            ? geometry::SubsampleStrands(loaded, size_t(config_.max_strands), HashCombine(config_.seed, 1))
            : loaded;
        if (!config_.head.empty()) {
            GROOMLIGHT_ASSIGN_OR_RETURN(head_, geometry::ReadHeadMesh(ResolveData(config_.head, data_dir_)));
            head_->Scale(float(config_.scale_to_meters));
            if (config_.head_albedo_texture) GROOMLIGHT_RETURN_IF_ERROR(MakeHeadTexture());
        }
        geometry::StrandStats stats = geometry::ComputeStats(truth_strands_);
        center_ = (Vec3d(stats.bbox_min) + Vec3d(stats.bbox_max)) * 0.5;
        radius_ = 0.5 * Length(Vec3d(stats.bbox_max) - Vec3d(stats.bbox_min));
        GROOMLIGHT_ASSIGN_OR_RETURN(rig_, BuildRig(config_.rig, center_, radius_, data_dir_));
        return Status();
    }

    // The truth head's albedo over its UVs: head_albedo times 0.75 + 0.25 cos(4 pi s) cos(2 pi t),
    // smooth enough for a coarse fitted texture to follow, varied enough to matter.
    Status MakeHeadTexture() {
        if (!head_->has_uvs())
            return absl::InvalidArgumentError(
                StrCat("head_albedo_texture: the head mesh '", config_.head, "' has no texture coordinates"));
        constexpr int kSide = 64;
        head_texture_image_ = capture::Image(kSide, kSide, 3);
        const Vec3d albedo = HeadAlbedo();
        for (int y = 0; y < kSide; ++y)
            for (int x = 0; x < kSide; ++x) {
                const double s = (x + 0.5) / kSide, t = 1 - (y + 0.5) / kSide;
                const double f = 0.75 + 0.25 * std::cos(4 * bsdf::kPi * s) * std::cos(2 * bsdf::kPi * t);
                for (int c = 0; c < 3; ++c)
                    head_texture_image_.pixels[(size_t(y) * kSide + x) * 3 + c] = float(albedo[size_t(c)] * f);
            }
        GROOMLIGHT_ASSIGN_OR_RETURN(head_texture_,
                                    render::HeadTexture::Create(head_texture_image_, *head_, "head_albedo_texture"));
        return Status();
    }

    // The truth, its imperfect copy (strands and lights as written) and the truth's scenes.
    Status MakeTruth() {
        truth_ = BuildTruthAppearance(truth_strands_, config_.appearance, config_.seed);
        truth_material_ = truth_.RenderMaterial();  // points at truth_'s effects: made once, here
        const ImperfectionConfig& imp = config_.imperfection;
        written_strands_ = PerturbStrandTangents(truth_strands_, imp.tangent_degrees, imp.tangent_wavelength,
                                                 HashCombine(config_.seed, 2), imp.tangent_coherence);
        written_lights_ = PerturbLights(rig_.lights, imp.light_position_error, imp.light_intensity_error,
                                        HashCombine(config_.seed, 3));
        render::SceneOptions scene_options;
        scene_options.default_radius = float(config_.radius);
        GROOMLIGHT_ASSIGN_OR_RETURN(
            scene_, render::HairScene::Create(truth_strands_, head_ ? &*head_ : nullptr, scene_options));
        if (head_) {
            GROOMLIGHT_ASSIGN_OR_RETURN(head_scene_, render::HairScene::Create(geometry::StrandSet{}, &*head_));
        }
        return Status();
    }

    // The temporary folder and the capture's manifest fields known before rendering.
    Status PrepareFolder() {
        std::error_code ec;
        final_dir_ = fs::absolute(out_dir_);
        tmp_ = final_dir_.parent_path() / (final_dir_.filename().string() + ".partial");
        fs::remove_all(tmp_, ec);
        for (const char* sub : {"images", "masks", "truth/images", "truth/pair_a", "truth/pair_b", "preview"}) {
            fs::create_directories(tmp_ / sub, ec);
            if (ec)
                return absl::PermissionDeniedError(
                    StrCat("synth: cannot create '", (tmp_ / sub).string(), "': ", ec.message()));
        }
        cleanup_.dir = tmp_;
        cap_.directory = tmp_;
        cap_.cameras = rig_.cameras;
        cap_.lights = written_lights_;
        cap_.hair = {"hair.hair", 1.0, config_.radius};
        // The head's albedo is the one the truth is rendered with (or left for stage 1 to fit).
        if (head_) cap_.head = capture::HeadReference{"head.obj", 1.0, std::nullopt};
        if (head_ && config_.declare_head_albedo && head_texture_) cap_.head->albedo_texture = "head_albedo.exr";
        else if (head_ && config_.declare_head_albedo) cap_.head->albedo = HeadAlbedo();
        for (size_t c : rig_.test_cameras) cap_.splits.test_cameras.push_back(rig_.cameras[c].id);
        for (size_t l : rig_.test_lights) cap_.splits.test_lights.push_back(rig_.lights[l].id);
        report_.strands = truth_strands_.num_strands();
        report_.points = truth_strands_.num_points();
        report_.cameras = rig_.cameras.size();
        report_.lights = rig_.lights.size();
        report_.tangent_degrees_measured = MeanSegmentAngleDegrees(truth_strands_, written_strands_);
        return Status();
    }

    std::vector<capture::PointLight> LightsOf(const std::vector<size_t>& ids) const {
        std::vector<capture::PointLight> out;
        for (size_t i : ids) out.push_back(rig_.lights[i]);
        return out;
    }

    render::RenderSettings Settings(size_t ci, int spp, uint64_t stream) const {
        render::RenderSettings s;
        s.spp = spp;
        s.max_bounces = config_.render.bounces;
        s.rr_depth = config_.render.rr_depth;
        s.seed = HashCombine(config_.seed, 100 + 3 * ci + stream);
        s.head_albedo = Vec3f(HeadAlbedo());
        s.head_texture = head_texture_.get();
        return s;
    }
    Vec3d HeadAlbedo() const { return {config_.head_albedo[0], config_.head_albedo[1], config_.head_albedo[2]}; }

    // A frame of the capture: the observed image and the noise-free one of the truth folder.
    Status AddFrame(size_t ci, size_t li, const std::string& mask_name, const capture::Image& observed,
                    const capture::Image& clean) {
        const capture::Camera& cam = rig_.cameras[ci];
        const std::string name = StrCat(cam.id, "_", rig_.lights[li].id, ".exr");
        capture::Frame f;
        f.camera = ci;
        f.light = li;
        f.image = "images/" + name;
        f.mask = mask_name;
        f.exposure = config_.imperfection.exposure;
        f.back_lit = IsBackLit(cam.Position(), rig_.lights[li].position, center_, config_.rig.back_lit_degrees);
        report_.back_lit_frames += f.back_lit;
        cap_.frames.push_back(f);
        GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(tmp_ / f.image, observed));
        return capture::WriteExr(tmp_ / "truth/images" / name, clean);
    }

    // A held-out frame: two independent renders, their mean as the image, the pair kept for
    // noise floors of any metric (groomlight eval).
    Status AddHeldOutFrame(size_t ci, size_t li, const std::string& mask_name, const capture::Image& mask,
                           const capture::Image& render_a, const capture::Image& render_b) {
        const float exposure = float(config_.imperfection.exposure);
        capture::Image a = capture::ColourChannels(render_a), b = capture::ColourChannels(render_b);
        ScaleImage(a, exposure);
        ScaleImage(b, exposure);
        FrameFloor floor{rig_.cameras[ci].id, rig_.lights[li].id};
        auto pair = metrics::CompareMasked(a, b, mask);
        if (pair.ok()) {
            floor.pair_psnr_db = pair->psnr_db;
            floor.floor_psnr_db = metrics::AveragedPairFloorDb(pair->psnr_db);
            report_.floors.push_back(floor);
        }
        const std::string name = StrCat(rig_.cameras[ci].id, "_", rig_.lights[li].id, ".exr");
        GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(tmp_ / "truth/pair_a" / name, a, false));
        GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(tmp_ / "truth/pair_b" / name, b, false));
        capture::Image avg = a;
        for (size_t i = 0; i < avg.pixels.size(); ++i) avg.pixels[i] = 0.5f * (a.pixels[i] + b.pixels[i]);
        return AddFrame(ci, li, mask_name, avg, avg);
    }

    // One camera: its training frames (with sensor noise) and held-out frames, and its mask.
    Status RenderCamera(size_t ci) {
        const capture::Camera& cam = rig_.cameras[ci];
        const ImperfectionConfig& imp = config_.imperfection;
        const bool test_camera = cap_.IsTestCamera(ci);
        std::vector<size_t> train, held;
        for (size_t li = 0; li < rig_.lights.size(); ++li)
            (test_camera || cap_.IsTestLight(li) ? held : train).push_back(li);
        render::RenderControl rcontrol;
        rcontrol.cancel = control_.cancel;
        // Rows of this camera's renders (one for training, two for held-out truth) as a share of all.
        const double renders = double(!train.empty()) + 2.0 * double(!held.empty());
        int pass = 0;
        std::mutex fraction_mu;
        if (control_.fraction)
            rcontrol.progress = [&](int rows_done, int rows_total) {
                std::lock_guard lock(fraction_mu);
                const double in_camera = (pass + double(rows_done) / std::max(1, rows_total)) / renders;
                control_.fraction((double(ci) + in_camera) / double(rig_.cameras.size()));
            };
        auto cam_start = std::chrono::steady_clock::now();
        std::vector<capture::Image> train_images, held_a, held_b;
        if (!train.empty()) {
            GROOMLIGHT_ASSIGN_OR_RETURN(
                train_images,
                render::RenderOlat(*scene_, truth_material_, cam, LightsOf(train),
                                   Settings(ci, config_.render.train_spp, 0), nullptr, rcontrol));
            ++pass;
        }
        if (!held.empty()) {
            GROOMLIGHT_ASSIGN_OR_RETURN(
                held_a,
                render::RenderOlat(*scene_, truth_material_, cam, LightsOf(held),
                                   Settings(ci, config_.render.truth_spp, 1), nullptr, rcontrol));
            ++pass;
            GROOMLIGHT_ASSIGN_OR_RETURN(
                held_b,
                render::RenderOlat(*scene_, truth_material_, cam, LightsOf(held),
                                   Settings(ci, config_.render.truth_spp, 2), nullptr, rcontrol));
        }
        const capture::Image& coverage = train.empty() ? held_a[0] : train_images[0];
        capture::Image mask = RasterizeHairMask(truth_strands_, head_scene_.get(), cam, &coverage);
        const std::string mask_name = StrCat("masks/", cam.id, ".png");
        GROOMLIGHT_RETURN_IF_ERROR(capture::WritePng(tmp_ / mask_name, mask, true));
        const SensorNoise noise{imp.photons_per_unit, imp.read_noise};
        for (size_t k = 0; k < train.size(); ++k) {
            capture::Image clean = capture::ColourChannels(train_images[k]);
            ScaleImage(clean, float(imp.exposure));
            capture::Image observed = clean;
            AddSensorNoise(observed, noise, HashCombine(config_.seed, 1000000 + ci * 1000 + train[k]));
            GROOMLIGHT_RETURN_IF_ERROR(AddFrame(ci, train[k], mask_name, observed, clean));
        }
        for (size_t k = 0; k < held.size(); ++k)
            GROOMLIGHT_RETURN_IF_ERROR(AddHeldOutFrame(ci, held[k], mask_name, mask, held_a[k], held_b[k]));
        if (!test_camera && sheet_images_.size() < 4) {  // a few training cameras' first lights
            std::vector<capture::Image> row;
            for (size_t k = 0; k < std::min<size_t>(6, train_images.size()); ++k) {
                row.push_back(capture::ColourChannels(train_images[k]));
                ScaleImage(row.back(), float(imp.exposure));
            }
            sheet_images_.push_back(std::move(row));
        }
        if (control_.progress)
            control_.progress(StrCat("camera ", ci + 1, "/", rig_.cameras.size(), " (", cam.id,
                                     test_camera ? ", held out" : "", "): ", train.size(), " training + ", held.size(),
                                     " held-out frames in ", std::round(Seconds(cam_start) * 10) / 10, " s"));
        return Status();
    }

    void Summarise() {
        report_.frames = cap_.frames.size();
        report_.test_frames = scene::FrameSplit(cap_).CountTest();
        if (report_.floors.empty()) return;
        std::vector<double> v;
        for (const auto& f : report_.floors) v.push_back(f.floor_psnr_db);
        std::sort(v.begin(), v.end());
        report_.floor_median_db = v[v.size() / 2];
        report_.floor_min_db = v.front();
    }

    // Reference data (the imperfect strands, the head, the manifest) and the contact sheet.
    Status WriteReferenceAndPreview() {
        GROOMLIGHT_RETURN_IF_ERROR(geometry::WriteStrands(written_strands_, tmp_ / "hair.hair"));
        GROOMLIGHT_RETURN_IF_ERROR(geometry::WriteStrands(truth_strands_, tmp_ / "truth/hair.hair"));
        if (head_) GROOMLIGHT_RETURN_IF_ERROR(geometry::WriteHeadMeshObj(*head_, tmp_ / "head.obj"));
        if (head_texture_) {  // full float: the capture's texture is the truth's, value for value
            GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(tmp_ / "head_albedo.exr", head_texture_image_, false));
            GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(tmp_ / "truth/head_albedo.exr", head_texture_image_, false));
        }
        GROOMLIGHT_RETURN_IF_ERROR(WriteTruthAppearance(tmp_ / "truth/appearance.bin", truth_));
        json synthetic = {{"generator", "groomlight synth"},
                          {"preset", config_.preset},
                          {"seed", config_.seed},
                          {"truth", "truth/ holds the truth; fitting must not read it"}};
        cap_.extra_json = json{{"synthetic", synthetic}}.dump();
        GROOMLIGHT_RETURN_IF_ERROR(capture::WriteCaptureManifest(cap_));
        if (sheet_images_.empty()) return Status();
        std::vector<std::vector<const capture::Image*>> rows;
        for (const auto& r : sheet_images_) {
            rows.emplace_back();
            for (const auto& im : r) rows.back().push_back(&im);
        }
        return capture::WritePng(tmp_ / "preview/contact_sheet.png", ContactSheet(rows));
    }

    Status WriteTruthDocument() {
        json floors = json::array();
        for (const auto& f : report_.floors)
            floors.push_back({{"camera", f.camera},
                              {"light", f.light},
                              {"pair_psnr_db", f.pair_psnr_db},
                              {"floor_psnr_db", f.floor_psnr_db}});
        report_.seconds = Seconds(t0_);
        const render::HairMaterial& m = truth_.material;
        json truth_doc = {{"format", kTruthFormat},
                          {"config", json::parse(SynthConfigToJson(config_))},
                          {"lights", LightsJson(rig_.lights)},
                          {"hair_center", {center_.x, center_.y, center_.z}},
                          {"hair_radius", radius_},
                          {"global",
                           {{"sigma_a_mean", {m.sigma_a.x, m.sigma_a.y, m.sigma_a.z}},
                            {"beta_m", config_.appearance.beta_m},
                            {"beta_n", config_.appearance.beta_n},
                            {"alpha_degrees", config_.appearance.alpha_degrees},
                            {"eta", config_.appearance.eta}}},
                          {"tangent_degrees_measured", report_.tangent_degrees_measured},
                          {"noise_floor",
                           {{"metric",
                             "PSNR (peak 1) in the hair mask of (A+B)/2 vs the noise-free image, from "
                             "two independent renders A and B at render.truth_spp"},
                            {"median_db", report_.floor_median_db},
                            {"min_db", report_.floor_min_db},
                            {"frames", floors}}},
                          {"timing", {{"seconds", report_.seconds}, {"render_seconds", report_.render_seconds}}}};
        std::string truth_text = truth_doc.dump(1);
        return WriteFileBytesAtomically(tmp_ / "truth/truth.json", truth_text.data(), truth_text.size());
    }

    StatusOr<SynthReport> Publish() {
        report_.bytes = DirectoryBytes(tmp_);
        std::error_code ec;
        if (fs::exists(final_dir_, ec)) fs::remove_all(final_dir_, ec);
        fs::rename(tmp_, final_dir_, ec);
        if (ec)
            return absl::InternalError(
                StrCat("synth: cannot move '", tmp_.string(), "' to '", final_dir_.string(), "': ", ec.message()));
        cleanup_.keep = true;
        return report_;
    }

    // The temporary folder goes unless the capture was published.
    struct Cleanup {
        fs::path dir;
        bool keep = false;
        ~Cleanup() {
            std::error_code e;
            if (!keep && !dir.empty()) fs::remove_all(dir, e);
        }
    };

    const SynthConfig& config_;
    const fs::path out_dir_, data_dir_;
    const SynthControl& control_;
    const std::chrono::steady_clock::time_point t0_;
    geometry::StrandSet truth_strands_, written_strands_;
    std::optional<geometry::HeadMesh> head_;
    Vec3d center_;
    double radius_ = 0;
    Rig rig_;
    TruthAppearance truth_;
    render::HairMaterial truth_material_;
    std::vector<capture::PointLight> written_lights_;
    std::unique_ptr<render::HairScene> scene_, head_scene_;
    capture::Image head_texture_image_;
    std::shared_ptr<const render::HeadTexture> head_texture_;
    fs::path final_dir_, tmp_;
    Cleanup cleanup_;
    capture::Capture cap_;
    SynthReport report_;
    std::vector<std::vector<capture::Image>> sheet_images_;
};

}  // namespace

StatusOr<SynthReport> Synthesize(const SynthConfig& config, const fs::path& out_dir, const fs::path& data_dir,
                                 const SynthControl& control) {
    Synthesizer synth(config, out_dir, data_dir, control);
    return synth.Run();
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
    } catch (const json::exception& e) { return absl::InvalidArgumentError(StrCat(file.string(), ": ", e.what())); }
    GROOMLIGHT_ASSIGN_OR_RETURN(t.strands, geometry::ReadStrands(capture_dir / "truth/hair.hair"));
    GROOMLIGHT_ASSIGN_OR_RETURN(t.appearance, ReadTruthAppearance(capture_dir / "truth/appearance.bin"));
    SetTruthGlobals(t.config.appearance, t.appearance);  // appearance.bin holds the arrays only
    return t;
}

}  // namespace groomlight::synth
