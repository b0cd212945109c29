#include "core/bundle/asset_bundle.h"

#include <gtest/gtest.h>

#include "core/base/binary_reader.h"
#include "core/base/rng.h"
#include "core/bundle/provenance.h"
#include "core/capture/image_io.h"

namespace groomlight::bundle {
namespace {

namespace fs = std::filesystem;

fs::path FreshDir(const std::string& name) {
    fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "bundle" / name;
    fs::remove_all(dir);
    return dir;
}

// A stage 1 with every value away from its default.
AssetBundle Stage1Only() {
    AssetBundle b;
    b.stage1 = stage1::Stage1Params({2, 3, 4}, {2, 2, 2}, 3, 5);
    b.stage1.Initialise(0.27, 0.41, 2.5, 1.57, {0.4, 0.7, 1.3});
    Pcg32 rng(3);
    for (size_t i = b.stage1.sigma_offset(); i < b.stage1.size(); ++i)
        b.stage1.raw()[i] += 0.2 * (rng.NextDouble() - 0.5);
    b.light_ids = {"L0", "L1", "L2"};
    return b;
}

std::string DocumentText(const fs::path& dir) {
    auto bytes = ReadFileBytes(dir / kDocumentFile);
    return bytes.ok() ? std::string(bytes->begin(), bytes->end()) : "";
}

TEST(AssetBundle, Stage1RoundTripsKeepingUnknownFields) {
    fs::path dir = FreshDir("stage1");
    AssetBundle b = Stage1Only();
    ASSERT_TRUE(b.Merge(R"({"metrics": {"x": 1}, "future_field": [1, 2]})").ok());
    ASSERT_TRUE(WriteBundle(dir, b).ok());
    auto back = ReadBundle(dir);
    ASSERT_TRUE(back.ok()) << back.status();
    const stage1::Stage1Params &p = b.stage1, &q = back->stage1;
    EXPECT_NEAR(q.beta_m(), p.beta_m(), 1e-12);
    EXPECT_NEAR(q.beta_n(), p.beta_n(), 1e-12);
    EXPECT_NEAR(q.eta(), p.eta(), 1e-12);
    EXPECT_NEAR(q.alpha_degrees(), p.alpha_degrees(), 1e-9);
    ASSERT_EQ(q.size(), p.size());
    for (size_t t = 0; t < p.sigma_size().texels(); ++t)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(q.SigmaTexel(t, c), p.SigmaTexel(t, c), 1e-6 * p.SigmaTexel(t, c));  // float EXR
    for (size_t t = 0; t < p.rotation_size().texels(); ++t)
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(q.RotationTexel(t, c), p.RotationTexel(t, c), 1e-7);
    for (size_t l = 0; l < p.num_lights(); ++l) EXPECT_NEAR(q.Gain(l, 1), p.Gain(l, 1), 1e-12);
    EXPECT_EQ(back->light_ids, b.light_ids);
    EXPECT_FALSE(back->residual);
    EXPECT_EQ(back->Field("future_field"), "[1,2]");
    // A rewrite of what was read keeps the unknown fields (forward compatible).
    ASSERT_TRUE(WriteBundle(dir, *back).ok());
    EXPECT_NE(DocumentText(dir).find("future_field"), std::string::npos);
    EXPECT_EQ(BundleFiles(dir), (std::vector<std::string>{kDocumentFile, kSigmaFile, kRotationFile}));
    // A corrupt volume is named.
    ASSERT_TRUE(capture::WriteExr(dir / kSigmaFile, capture::Image(3, 3, 3), false).ok());
    auto bad = ReadBundle(dir);
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.status().message().find("sigma_a.exr"), std::string::npos) << bad.status();
}

TEST(AssetBundle, TheSectionsItOwnsCannotBePatched) {
    AssetBundle b = Stage1Only();
    EXPECT_FALSE(b.Merge(R"({"stage1": {}})").ok());
    EXPECT_FALSE(b.Merge(R"([1])").ok());
    EXPECT_TRUE(b.Merge(R"({"provenance": {"seed": 3}})").ok());
    EXPECT_TRUE(b.Merge(R"({"provenance": {"software": "x"}})").ok());
    EXPECT_EQ(b.Field("provenance"), R"({"seed":3,"software":"x"})");
    EXPECT_EQ(b.Field("absent"), "null");
}

TEST(AssetBundle, AKeptResidualReadsBackAndADroppedOneLeavesStage1Alone) {
    fs::path dir = FreshDir("residual");
    AssetBundle b = Stage1Only();
    stage2::ResidualConfig c;
    c.view_degree = 1;
    stage2::ResidualModel model(c, 5);
    Pcg32 rng(9);
    for (double& x : model.coeffs()) x = rng.NextDouble() * 2 - 1;
    b.residual = Residual{model, false, R"({"selection": [{"validation_gain_db": 0.4}]})"};
    ASSERT_TRUE(WriteBundle(dir, b).ok());
    auto kept = ReadBundle(dir);
    ASSERT_TRUE(kept.ok()) << kept.status();
    ASSERT_TRUE(kept->residual && kept->residual->model);
    EXPECT_EQ(kept->residual->model->config().view_degree, 1);
    EXPECT_EQ(kept->residual->model->coeffs()[3], double(float(model.coeffs()[3])));
    EXPECT_FALSE(kept->residual->whole_image);
    // The GaussianHair-like baseline says so, so that readers render its residual alone.
    b.residual->whole_image = true;
    ASSERT_TRUE(WriteBundle(dir, b).ok());
    EXPECT_TRUE(ReadBundle(dir)->residual->whole_image);
    // Dropped: no file, the search still recorded, stage 1 kept.
    b.residual = Residual{std::nullopt, false,
                          R"({"reason": "gained too little", "selection": [{"validation_gain_db": 0.01}]})"};
    ASSERT_TRUE(WriteBundle(dir, b).ok());
    EXPECT_FALSE(fs::exists(dir / kResidualFile));
    auto dropped = ReadBundle(dir);
    ASSERT_TRUE(dropped.ok()) << dropped.status();
    ASSERT_TRUE(dropped->residual);
    EXPECT_TRUE(dropped->residual->dropped());
    const std::string doc = DocumentText(dir);
    EXPECT_NE(doc.find("\"dropped\": true"), std::string::npos);
    EXPECT_NE(doc.find("\"validation_gain_db\": 0.01"), std::string::npos);
    EXPECT_NE(doc.find("\"eta\": 1.57"), std::string::npos);
}

TEST(AssetBundle, StrandEditsRoundTripAndLeaveWithTheEdit) {
    fs::path dir = FreshDir("strands");
    AssetBundle b = Stage1Only();
    b.strand_absorption = StrandAbsorption{10, {{3, {0.5, 0.6, 0.7}}, {9, {1, 2, 3}}}};
    ASSERT_TRUE(WriteBundle(dir, b).ok());
    auto back = ReadBundle(dir);
    ASSERT_TRUE(back.ok() && back->strand_absorption) << back.status();
    EXPECT_EQ(back->strand_absorption->strands, 10u);
    EXPECT_EQ(back->strand_absorption->sigma_a.at(9).z, 3.0);
    b.strand_absorption.reset();
    ASSERT_TRUE(WriteBundle(dir, b).ok());
    EXPECT_FALSE(fs::exists(dir / kStrandAbsorptionFile));
    // An id past the groom is named.
    const std::string bad = R"({"format": "groomlight.strand-absorption/1", "strands": 2, "sigma_a": [[5, 1, 1, 1]]})";
    ASSERT_TRUE(WriteFileBytesAtomically(dir / kStrandAbsorptionFile, bad.data(), bad.size()).ok());
    auto wrong = ReadBundle(dir);
    ASSERT_FALSE(wrong.ok());
    EXPECT_NE(wrong.status().message().find("strand 5 of 2"), std::string::npos) << wrong.status();
}

TEST(Provenance, CaptureDigestFollowsEveryByteOfTheCapture) {
    fs::path dir = FreshDir("capture");
    fs::create_directories(dir / "images");
    capture::Capture cap;
    cap.directory = dir;
    cap.cameras.push_back(capture::Camera::LookAt("c", 4, 4, {0, 0, 1}, {0, 0, 0}, {0, 1, 0}, 30));
    cap.lights.push_back({"L", {0, 1, 1}, {1, 1, 1}});
    capture::Frame f;
    f.image = "images/a.exr";
    cap.frames.push_back(f);
    cap.hair.strands = "hair.data";
    auto write = [&](const std::string& name, const std::string& bytes) {
        ASSERT_TRUE(WriteFileBytesAtomically(dir / name, bytes.data(), bytes.size()).ok());
    };
    write("images/a.exr", "image bytes");
    write("hair.data", "strand bytes");
    auto d1 = CaptureDigest(cap);
    ASSERT_TRUE(d1.ok()) << d1.status();
    EXPECT_EQ(d1->size(), 64u);
    EXPECT_EQ(*CaptureDigest(cap), *d1);
    write("hair.data", "strand bytez");
    EXPECT_NE(*CaptureDigest(cap), *d1);
    write("hair.data", "strand bytes");
    cap.lights[0].intensity.x = 2;  // the manifest counts too
    EXPECT_NE(*CaptureDigest(cap), *d1);
    EXPECT_NE(SoftwareVersion().find("groomlight "), std::string::npos);
}

}  // namespace
}  // namespace groomlight::bundle
