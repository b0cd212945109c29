#include "core/synth/synthesize.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <tbb/global_control.h>

#include <gtest/gtest.h>

#include "core/base/binary_reader.h"
#include "core/capture/image_io.h"
#include "core/geometry/head_mesh.h"
#include "core/geometry/strand_io.h"
#include "core/synth/imperfection.h"
#include "core/synth/rig.h"

namespace groomlight::synth {
namespace {

namespace fs = std::filesystem;
const fs::path kData = GROOMLIGHT_SHARED_DATA;
const fs::path kOut = fs::path(GROOMLIGHT_TEST_OUTPUT) / "synth";

SynthConfig Tiny(std::initializer_list<std::string> overrides = {}) {
    auto c = Preset("tiny");
    EXPECT_TRUE(c.ok());
    for (const std::string& o : overrides) {
        c = ApplyOverride(*c, o);
        EXPECT_TRUE(c.ok()) << c.status();
    }
    return *c;
}

fs::path Make(const std::string& name, const SynthConfig& config, SynthReport* report = nullptr) {
    fs::path dir = kOut / name;
    SynthControl control;
    control.overwrite = true;
    auto r = Synthesize(config, dir, kData, control);
    EXPECT_TRUE(r.ok()) << r.status();
    if (report && r.ok()) *report = *r;
    return dir;
}

std::vector<uint8_t> Bytes(const fs::path& p) {
    auto b = ReadFileBytes(p);
    EXPECT_TRUE(b.ok()) << b.status();
    return b.ok() ? *b : std::vector<uint8_t>{};
}

TEST(Synth, TinyPassesTheCaptureCheck) {
    SynthReport report;
    fs::path dir = Make("check", Tiny(), &report);
    capture::ManifestReport issues;
    auto cap = capture::LoadCapture(dir, {}, &issues);
    ASSERT_TRUE(cap.ok()) << cap.status();
    capture::CheckCaptureFiles(*cap, issues);
    EXPECT_TRUE(issues.ok()) << issues.ToStatus("tiny");
    EXPECT_EQ(cap->cameras.size(), 4u);
    EXPECT_EQ(cap->lights.size(), 8u);
    EXPECT_EQ(cap->frames.size(), 32u);
    EXPECT_EQ(cap->splits.test_cameras.size(), 1u);
    EXPECT_EQ(cap->splits.test_lights.size(), 2u);
    EXPECT_EQ(report.test_frames, 8u + 3u * 2u);
    EXPECT_FALSE(fs::exists(kOut / "check.partial"));
    // The floor is measured for every held-out frame and is finite.
    ASSERT_EQ(report.floors.size(), report.test_frames);
    for (const auto& f : report.floors) EXPECT_TRUE(std::isfinite(f.floor_psnr_db)) << f.camera << " " << f.light;
}

// A truth head texture: declared as the capture's albedo_texture with the truth's own values,
// and refused, naming the field, for a mesh without texture coordinates.
TEST(Synth, AHeadTextureIsDeclaredWithTheTruthsValuesAndNeedsUvs) {
    const fs::path dir = Make("head-texture", Tiny({"head=sintel/head.obj", "head_albedo_texture=true"}));
    capture::ManifestReport issues;
    auto cap = capture::LoadCapture(dir, {}, &issues);
    ASSERT_TRUE(cap.ok()) << cap.status();
    capture::CheckCaptureFiles(*cap, issues);
    EXPECT_TRUE(issues.ok()) << issues.ToStatus("textured tiny");
    ASSERT_TRUE(cap->head);
    EXPECT_FALSE(cap->head->albedo);
    EXPECT_EQ(cap->head->albedo_texture, "head_albedo.exr");
    auto image = capture::ReadImage(dir / "head_albedo.exr");
    ASSERT_TRUE(image.ok());
    ASSERT_EQ(image->width, 64);
    // head_albedo (0.35, 0.25, 0.2) times 0.75 + 0.25 cos(4 pi s) cos(2 pi t): 0.75 on average.
    double mean_red = 0;
    for (size_t i = 0; i < image->pixels.size(); i += 3) mean_red += image->pixels[i];
    EXPECT_NEAR(mean_red / (64 * 64), 0.35 * 0.75, 1e-6);
    SynthControl control;
    control.overwrite = true;
    auto refused = Synthesize(Tiny({"head_albedo_texture=true"}), kOut / "head-texture-no-uvs", kData, control);
    ASSERT_FALSE(refused.ok());
    EXPECT_NE(refused.status().message().find("head_albedo_texture: the head mesh"), std::string::npos)
        << refused.status();
}

TEST(Synth, EnsurePresetCaptureMakesItOnce) {
    fs::path dir = kOut / "ensure-tiny";
    fs::remove_all(dir);
    ASSERT_TRUE(EnsurePresetCapture("tiny", dir, GROOMLIGHT_SHARED_DATA).ok());
    ASSERT_TRUE(fs::exists(dir / "capture.json"));
    auto written = fs::last_write_time(dir / "capture.json");
    ASSERT_TRUE(EnsurePresetCapture("tiny", dir, GROOMLIGHT_SHARED_DATA).ok());
    EXPECT_EQ(fs::last_write_time(dir / "capture.json"), written) << "an existing capture is kept";
    EXPECT_FALSE(EnsurePresetCapture("no-such-preset", kOut / "ensure-none", GROOMLIGHT_SHARED_DATA).ok());
    // A capture made from an older truth (here: its recorded config edited) is made again.
    auto bytes = ReadFileBytes(dir / "truth/truth.json");
    ASSERT_TRUE(bytes.ok());
    std::string text(bytes->begin(), bytes->end());
    size_t at = text.find("\"haze_strength\"");
    ASSERT_NE(at, std::string::npos);
    text.insert(at, "\"haze_strength_old\": 0, ");
    ASSERT_TRUE(WriteFileBytesAtomically(dir / "truth/truth.json", text.data(), text.size()).ok());
    ASSERT_TRUE(EnsurePresetCapture("tiny", dir, GROOMLIGHT_SHARED_DATA).ok());
    auto again = ReadFileBytes(dir / "truth/truth.json");
    ASSERT_TRUE(again.ok());
    EXPECT_EQ(std::string(again->begin(), again->end()).find("haze_strength_old"), std::string::npos) << "made again";
}

TEST(Synth, SameSeedSameCaptureWhateverTheThreadCount) {
    SynthConfig c = Tiny({"render/train_spp=4", "render/truth_spp=8"});
    fs::path a, b;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        a = Make("det_a", c);
    }
    b = Make("det_b", c);
    c.seed = 2;
    fs::path other = Make("det_c", c);
    for (const char* f : {"capture.json", "hair.hair", "masks/cam00.png", "truth/appearance.bin"}) {
        EXPECT_EQ(Bytes(a / f), Bytes(b / f)) << f;
    }
    // EXR headers carry a time stamp: compare the pixels.
    auto pixels = [](const fs::path& p) {
        auto im = capture::ReadImage(p);
        EXPECT_TRUE(im.ok()) << im.status();
        return im.ok() ? im->pixels : std::vector<float>{};
    };
    for (const char* f : {"images/cam00_L000.exr", "images/cam01_L003.exr", "truth/images/cam02_L001.exr"})
        EXPECT_EQ(pixels(a / f), pixels(b / f)) << f;
    EXPECT_NE(pixels(a / "images/cam00_L000.exr"), pixels(other / "images/cam00_L000.exr"));
    EXPECT_NE(Bytes(a / "hair.hair"), Bytes(other / "hair.hair"));
}

TEST(Synth, TruthFolderRoundTrips) {
    SynthConfig c = Tiny({"render/train_spp=2", "render/truth_spp=4"});
    SynthReport report;
    fs::path dir = Make("truth", c, &report);
    auto truth = ReadSynthTruth(dir);
    ASSERT_TRUE(truth.ok()) << truth.status();
    EXPECT_EQ(SynthConfigToJson(truth->config), SynthConfigToJson(c));
    // The strands are the unperturbed source strands, in metres.
    auto source = geometry::ReadStrands(kData / c.strands);
    ASSERT_TRUE(source.ok());
    source->scale_to_meters = c.scale_to_meters;
    geometry::ConvertToMeters(*source);
    ASSERT_EQ(truth->strands.points.size(), source->points.size());
    for (size_t i = 0; i < source->points.size(); ++i) ASSERT_EQ(truth->strands.points[i], source->points[i]) << i;
    // The appearance arrays are those the generator builds from the config and seed.
    TruthAppearance rebuilt = BuildTruthAppearance(*source, c.appearance, c.seed);
    EXPECT_EQ(truth->appearance.strand_wisp, rebuilt.strand_wisp);
    EXPECT_EQ(truth->appearance.strand_odd, rebuilt.strand_odd);
    EXPECT_EQ(truth->appearance.effects.strand_glint, rebuilt.effects.strand_glint);
    EXPECT_EQ(truth->appearance.effects.strand_roughness_scale, rebuilt.effects.strand_roughness_scale);
    ASSERT_EQ(truth->appearance.material.point_sigma_a.size(), rebuilt.material.point_sigma_a.size());
    for (size_t i = 0; i < rebuilt.material.point_sigma_a.size(); ++i)
        ASSERT_EQ(truth->appearance.material.point_sigma_a[i], rebuilt.material.point_sigma_a[i]);
    EXPECT_EQ(truth->appearance.material.beta_m, rebuilt.material.beta_m);
    // True lights are the rig's; the manifest's carry the calibration error.
    auto cap = capture::LoadCapture(dir);
    ASSERT_TRUE(cap.ok());
    ASSERT_EQ(truth->lights.size(), cap->lights.size());
    double max_offset = 0;
    for (size_t i = 0; i < cap->lights.size(); ++i) {
        EXPECT_EQ(truth->lights[i].id, cap->lights[i].id);
        max_offset = std::max(max_offset, Length(truth->lights[i].position - cap->lights[i].position));
    }
    EXPECT_GT(max_offset, 0.0);
    EXPECT_LT(max_offset, 0.06);  // 1 cm per axis: 6 cm is > 3.4 sigma for 3 axes x 8 lights
    EXPECT_EQ(truth->floors.size(), report.floors.size());
    EXPECT_NEAR(truth->floor_median_db, report.floor_median_db, 1e-9);
    // Truth appearance of a strand: colour gradient root to tip, odd strands, glints present.
    size_t odd = 0, glints = 0;
    for (size_t s = 0; s < rebuilt.strand_odd.size(); ++s) {
        odd += rebuilt.strand_odd[s];
        glints += rebuilt.effects.strand_glint[s] > 0;
    }
    EXPECT_GT(odd, 0u);
    EXPECT_GT(glints, 0u);
    const auto& sig = rebuilt.material.point_sigma_a;
    EXPECT_GT(sig[0].z, sig[source->offsets[1] - 1].z);  // tip lighter than root
}

TEST(Synth, ZeroImperfectionGivesTheTruthStrandsAndLights) {
    fs::path dir = Make("zero",
                        Tiny({"imperfection/tangent_degrees=0", "imperfection/light_position_error=0",
                              "imperfection/light_intensity_error=0", "render/train_spp=2", "render/truth_spp=2"}));
    EXPECT_EQ(Bytes(dir / "hair.hair"), Bytes(dir / "truth/hair.hair"));
    auto truth = ReadSynthTruth(dir);
    auto cap = capture::LoadCapture(dir);
    ASSERT_TRUE(truth.ok() && cap.ok());
    for (size_t i = 0; i < cap->lights.size(); ++i) {
        EXPECT_EQ(truth->lights[i].position, cap->lights[i].position);
        EXPECT_EQ(truth->lights[i].intensity, cap->lights[i].intensity);
    }
}

TEST(Synth, TangentPerturbationTurnsTangentsByTheConfiguredAngle) {
    auto source = geometry::ReadStrands(kData / "sintel/sintel_hair_16pt.tfx");
    ASSERT_TRUE(source.ok());
    geometry::StrandSet set = geometry::SubsampleStrands(*source, 500, 4);
    for (double deg : {1.0, 3.0, 6.0}) {
        geometry::StrandSet p = PerturbStrandTangents(set, deg, 0.04, 9);
        // Mean of a Rayleigh-like angle is ~0.89 of the RMS; polyline sampling lowers it a bit.
        double mean = MeanSegmentAngleDegrees(set, p);
        EXPECT_GT(mean, 0.6 * deg) << deg;
        EXPECT_LT(mean, 1.2 * deg) << deg;
        double max_move = 0;
        for (size_t i = 0; i < set.points.size(); ++i)
            max_move = std::max(max_move, double(Length(p.points[i] - set.points[i])));
        EXPECT_LE(max_move, 2 * std::sqrt(2.0) * std::tan(deg * M_PI / 180) * 0.04 / (2 * M_PI) * 1.0001);
        for (size_t s = 0; s < set.num_strands(); ++s) EXPECT_EQ(p.root(s), set.root(s));  // roots stay on the scalp
    }
    geometry::StrandSet same = PerturbStrandTangents(set, 0, 0.04, 9);
    EXPECT_EQ(same.points, set.points);
}

// Independent visibility: brute-force ray-triangle tests against the head mesh, no Embree.
bool HiddenByHead(const geometry::HeadMesh& head, const Vec3d& eye, const Vec3d& point) {
    Vec3d d = point - eye;
    double len = Length(d);
    d = d / len;
    for (const auto& tri : head.triangles) {
        Vec3d a(head.positions[tri[0]]), b(head.positions[tri[1]]), c(head.positions[tri[2]]);
        Vec3d e1 = b - a, e2 = c - a, pv = Cross(d, e2);
        double det = Dot(e1, pv);
        if (std::abs(det) < 1e-14) continue;
        Vec3d tv = eye - a;
        double u = Dot(tv, pv) / det;
        if (u < 0 || u > 1) continue;
        Vec3d qv = Cross(tv, e1);
        double v = Dot(d, qv) / det;
        if (v < 0 || u + v > 1) continue;
        double t = Dot(e2, qv) / det;
        if (t > 1e-6 && t < len * (1 - 1e-3)) return true;
    }
    return false;
}

TEST(Synth, MasksCoverTheProjectedStrandPoints) {
    fs::path dir = Make("masks", Tiny({"render/train_spp=2", "render/truth_spp=2"}));
    auto cap = capture::LoadCapture(dir);
    auto truth = ReadSynthTruth(dir);
    auto head = geometry::ReadHeadMesh(dir / "head.obj");
    ASSERT_TRUE(cap.ok() && truth.ok() && head.ok());
    size_t checked = 0, hidden = 0;
    for (const capture::Camera& cam : cap->cameras) {
        auto mask = capture::ReadMask(dir / "masks" / (cam.id + ".png"));
        ASSERT_TRUE(mask.ok()) << mask.status();
        size_t ones = 0;
        for (float v : mask->pixels) ones += v > 0.5f;
        EXPECT_LT(ones, mask->pixels.size() / 2) << cam.id << ": mask is not mostly hair";
        for (size_t i = 0; i < truth->strands.points.size(); i += 7) {
            Vec3d p(truth->strands.points[i]);
            auto px = cam.Project(p);
            if (!px) continue;
            int x = int(std::lround(px->x)), y = int(std::lround(px->y));
            if (x < 0 || y < 0 || x >= cam.width || y >= cam.height) continue;
            if (HiddenByHead(*head, cam.Position(), p)) {
                ++hidden;
                continue;
            }
            ++checked;
            EXPECT_GT(mask->at(x, y, 0), 0.5f) << cam.id << " point " << i << " at " << x << "," << y;
        }
    }
    EXPECT_GT(checked, 500u);
    EXPECT_GT(hidden, 50u);  // the head does hide part of the hair from some cameras
}

TEST(Synth, SensorNoiseMatchesTheConfiguredModel) {
    SynthConfig c = Tiny({"render/train_spp=4", "render/truth_spp=4", "imperfection/photons_per_unit=500",
                          "imperfection/read_noise=0.01"});
    fs::path dir = Make("noise", c);
    auto cap = capture::LoadCapture(dir);
    ASSERT_TRUE(cap.ok());
    SensorNoise model{500, 0.01};
    double sum = 0, sum2 = 0, n = 0, bright_sum2 = 0, bright_n = 0;
    size_t held_out_identical = 0, held_out = 0;
    for (const auto& f : cap->frames) {
        auto observed = capture::ReadImage(dir / f.image);
        auto clean = capture::ReadImage(dir / "truth/images" / fs::path(f.image).filename());
        ASSERT_TRUE(observed.ok() && clean.ok());
        bool test = cap->IsTestCamera(f.camera) || cap->IsTestLight(f.light);
        if (test) {
            ++held_out;
            held_out_identical += observed->pixels == clean->pixels;
            continue;
        }
        for (size_t i = 0; i < observed->pixels.size(); ++i) {
            double v = clean->pixels[i];
            double z = (observed->pixels[i] - v) / model.Sigma(v);
            sum += z;
            sum2 += z * z;
            ++n;
            if (v > 0.05) {
                bright_sum2 += z * z;
                ++bright_n;
            }
        }
    }
    double mean = sum / n, var = sum2 / n - mean * mean;
    EXPECT_NEAR(mean, 0.0, 0.02) << n << " samples";
    EXPECT_NEAR(var, 1.0, 0.03);
    ASSERT_GT(bright_n, 1000);  // shot-noise dominated pixels follow the model too
    EXPECT_NEAR(bright_sum2 / bright_n, 1.0, 0.08);
    EXPECT_EQ(held_out_identical, held_out);  // held-out truth carries no sensor noise
}

TEST(Synth, BackLitFramesAreMarkedByGeometry) {
    fs::path dir = Make(
        "backlit", Tiny({"render/train_spp=1", "render/truth_spp=1", "rig/lights=16", "rig/back_lit_degrees=120"}));
    auto cap = capture::LoadCapture(dir);
    auto truth = ReadSynthTruth(dir);
    ASSERT_TRUE(cap.ok() && truth.ok());
    size_t marked = 0;
    for (const auto& f : cap->frames) {
        // The angle at the hair centre between camera and true light position, from the cosine rule.
        Vec3d c = cap->cameras[f.camera].Position() - truth->hair_center;
        Vec3d l = truth->lights[f.light].position - truth->hair_center;
        double cos_angle = (LengthSquared(c) + LengthSquared(l) - LengthSquared(c - l)) / (2 * Length(c) * Length(l));
        double degrees = std::acos(cos_angle) * 180 / M_PI;
        EXPECT_EQ(f.back_lit, degrees > 120)
            << cap->cameras[f.camera].id << " " << cap->lights[f.light].id << " " << degrees;
        marked += f.back_lit;
    }
    EXPECT_GT(marked, 0u);
    EXPECT_LT(marked, cap->frames.size() / 2);
}

TEST(Synth, ConfigOverridesNameBadFields) {
    auto c = Preset("tiny");
    ASSERT_TRUE(c.ok());
    auto bad = ApplyOverride(*c, "rig/lightz=3");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.status().message().find("/rig/lightz"), std::string::npos) << bad.status();
    auto wrong_type = ApplyOverride(*c, "rig/lights=\"many\"");
    ASSERT_FALSE(wrong_type.ok());
    EXPECT_NE(wrong_type.status().message().find("wrong type"), std::string::npos);
    auto ok = ApplyOverride(*c, "appearance.glint_fraction=0");
    ASSERT_TRUE(ok.ok());
    EXPECT_EQ(ok->appearance.glint_fraction, 0);
    EXPECT_FALSE(Preset("huge").ok());
    SynthConfig invalid = *c;
    invalid.rig.test_cameras = invalid.rig.cameras;
    auto status = ValidateSynthConfig(invalid);
    EXPECT_NE(status.message().find("rig/test_cameras"), std::string::npos);
    for (const std::string& name : PresetNames()) EXPECT_TRUE(ValidateSynthConfig(*Preset(name)).ok()) << name;
}

TEST(Synth, RigCamerasLookAtTheHairAndLightsSitOnTheDome) {
    RigConfig rc;
    rc.cameras = 6;
    rc.ring_elevations_degrees = {0, 40};
    rc.lights = 12;
    Vec3d center(0.1, 1.5, -0.05);
    for (const char* layout : {"lightstage", "fibonacci"}) {
        rc.light_layout = layout;
        auto rig = BuildRig(rc, center, 0.2, kData);
        ASSERT_TRUE(rig.ok()) << rig.status();
        ASSERT_EQ(rig->cameras.size(), 6u);
        for (const auto& cam : rig->cameras) {
            auto px = cam.Project(center);
            ASSERT_TRUE(px);
            EXPECT_NEAR(px->x, (cam.width - 1) / 2.0, 0.6);
            EXPECT_NEAR(px->y, (cam.height - 1) / 2.0, 0.6);
            EXPECT_NEAR(Length(cam.Position() - center), rc.camera_distance * 0.2, 1e-9);
        }
        ASSERT_EQ(rig->lights.size(), 12u);
        double min_gap = 1e9;
        for (size_t i = 0; i < rig->lights.size(); ++i) {
            EXPECT_NEAR(Length(rig->lights[i].position - center), rc.dome_radius, 1e-9);
            for (size_t j = 0; j < i; ++j)
                min_gap = std::min(min_gap, Length(rig->lights[i].position - rig->lights[j].position));
        }
        EXPECT_GT(min_gap, 0.3 * rc.dome_radius) << layout << ": lights spread over the dome";
    }
}

}  // namespace
}  // namespace groomlight::synth
