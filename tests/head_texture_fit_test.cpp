// A head whose albedo is an image over its UVs, through stage 1 and its held-out scoring: a
// texture that holds the declared albedo everywhere the mesh's UVs reach (and another colour
// elsewhere, so that its mean differs) fits and scores as the capture that states the albedo.
#include <algorithm>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/geometry/head_mesh.h"
#include "core/pipeline/fit_job.h"
#include "core/synth/synthesize.h"
#include "tests/bundle_compare.h"

namespace groomlight {
namespace {

namespace fs = std::filesystem;
const fs::path kOut = fs::path(GROOMLIGHT_TEST_OUTPUT) / "head_texture";

// The head's vertices mapped by x and y into s in [0.05, 0.45], t in [0.05, 0.95].
Status GivePlanarUvs(const fs::path& obj) {
    GROOMLIGHT_ASSIGN_OR_RETURN(geometry::HeadMesh mesh, geometry::ReadHeadMesh(obj));
    Vec3f lo = mesh.positions[0], hi = lo;
    for (const Vec3f& p : mesh.positions)
        for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], p[c]), hi[c] = std::max(hi[c], p[c]);
    mesh.uvs.clear();
    for (const Vec3f& p : mesh.positions)
        mesh.uvs.emplace_back(0.05f + 0.4f * (p.x - lo.x) / (hi.x - lo.x), 0.05f + 0.9f * (p.y - lo.y) / (hi.y - lo.y));
    return geometry::WriteHeadMeshObj(mesh, obj);
}

// 16 x 16 texels: `albedo` in the left half (where the UVs lie), 0.9 grey in the right half.
capture::Image HalfTexture(const Vec3d& albedo) {
    capture::Image im(16, 16, 3);
    for (int y = 0; y < 16; ++y)
        for (int x = 0; x < 16; ++x)
            for (int c = 0; c < 3; ++c) im.pixels[(size_t(y) * 16 + x) * 3 + c] = x < 8 ? float(albedo[c]) : 0.9f;
    return im;
}

nlohmann::json Stage1Of(const fs::path& bundle) {
    std::ifstream in(bundle / "appearance.json");
    return nlohmann::json::parse(in);
}

TEST(HeadTextureFit, ATextureHoldingTheAlbedoFitsAndScoresAsTheStatedAlbedo) {
    auto preset = synth::Preset("tiny");
    ASSERT_TRUE(preset.ok());
    const fs::path stated = kOut / "stated", textured = kOut / "textured";
    synth::SynthControl control;
    control.overwrite = true;
    ASSERT_TRUE(synth::Synthesize(*preset, stated, GROOMLIGHT_SHARED_DATA, control).ok());
    // Both captures get the same mesh, with UVs; one states the albedo, one gives the texture.
    auto cap = capture::LoadCapture(stated);
    ASSERT_TRUE(cap.ok() && cap->head && cap->head->albedo) << cap.status();
    const Vec3d albedo = *cap->head->albedo;
    ASSERT_TRUE(GivePlanarUvs(stated / cap->head->mesh).ok());
    fs::remove_all(textured);
    fs::copy(stated, textured, fs::copy_options::recursive);
    ASSERT_TRUE(capture::WriteExr(textured / "head_albedo.exr", HalfTexture(albedo), false).ok());
    cap->head->albedo.reset();
    cap->head->albedo_texture = "head_albedo.exr";
    { std::ofstream(textured / "capture.json") << capture::CaptureManifestToJson(*cap); }
    pipeline::FitConfig config;
    ASSERT_TRUE(pipeline::ApplyFitConfigText(
                    R"({"iterations": 30, "select_bounces": false, "select_correctives": false,
                        "validate_every": 0, "patience": 0, "heldout_spp": 16})",
                    "test", config)
                    .ok());
    for (const fs::path& dir : {stated, textured}) {
        auto loaded = capture::LoadCapture(dir);
        ASSERT_TRUE(loaded.ok()) << loaded.status();
        fs::remove_all(dir.string() + "-fit");
        auto r = pipeline::RunStage1Job(*loaded, config, dir.string() + "-fit", "test", {});
        ASSERT_TRUE(r.ok()) << dir << ": " << r.status();
    }
    const nlohmann::json a = Stage1Of(stated.string() + "-fit"), b = Stage1Of(textured.string() + "-fit");
    // The texture is read back, not fitted: the bundle records its mean and says where it came from.
    EXPECT_EQ(b["provenance"]["head_albedo"], "the manifest's albedo_texture");
    EXPECT_NEAR(b["stage1"]["head_albedo"][0].get<double>(), (albedo.x + 0.9) / 2, 1e-6);
    // Everything the fit rendered saw the albedo where the UVs lie, not that mean.
    for (const char* p : {"beta_m", "beta_n", "alpha_degrees", "eta"})
        EXPECT_NEAR(a["stage1"][p].get<double>(), b["stage1"][p].get<double>(),
                    1e-5 * std::abs(a["stage1"][p].get<double>()))
            << p;
    const double pa = a["metrics"]["stage1_heldout_psnr_db"], pb = b["metrics"]["stage1_heldout_psnr_db"];
    EXPECT_NEAR(pa, pb, 0.01);
    for (const char* volume : {"sigma_a.exr", "rotation.exr"})
        ExpectSameVolume(fs::path(stated.string() + "-fit") / volume, fs::path(textured.string() + "-fit") / volume,
                         1e-4);
    ExpectSameNumbers(a["stage1"]["light_gains"], b["stage1"]["light_gains"], "/stage1/light_gains", 1e-4);
}

}  // namespace
}  // namespace groomlight
