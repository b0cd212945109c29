// The pbrt-v4 export against a checker written from the format's documentation
// (pbrt_scene_parser.h): real Sintel strands with a two-colour absorption, a capture-style
// camera, point lights and the head; control points and materials read back from the file. The
// checker itself is shown to reject the mistakes it exists to catch.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "core/geometry/strand_io.h"
#include "core/pbrt/pbrt_export.h"
#include "core/pbrt/pbrt_scene_parser.h"

namespace groomlight::pbrt {
namespace {

namespace fs = std::filesystem;
const fs::path kData = GROOMLIGHT_SHARED_DATA;

std::string ReadText(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

TEST(PbrtExport, SintelSceneParsesAndKeepsGeometryAndAbsorption) {
    auto full = geometry::ReadStrands(kData / "sintel/sintel_hair_16pt.tfx");
    ASSERT_TRUE(full.ok()) << full.status();
    geometry::StrandSet strands = geometry::SubsampleStrands(*full, 300, 7);
    geometry::ConvertToMeters(strands);
    auto head = geometry::ReadHeadMesh(kData / "sintel/head.obj");
    ASSERT_TRUE(head.ok()) << head.status();
    head->Scale(float(full->scale_to_meters));

    // Two hair colours, strand by strand, with a little variation along each strand.
    render::HairMaterial m;
    m.beta_m = 0.27f;
    m.beta_n = 0.41f;
    m.alpha_degrees = 2.5f;
    m.eta = 1.56f;
    const Vec3f dark(2.0f, 3.0f, 5.0f), blond(0.2f, 0.35f, 0.7f);
    for (size_t s = 0; s < strands.num_strands(); ++s)
        for (uint32_t p = strands.offsets[s]; p < strands.offsets[s + 1]; ++p)
            m.point_sigma_a.push_back((s % 3 == 0 ? blond : dark) *
                                      (1.f + 0.02f * float((p - strands.offsets[s]) % 2)));

    PbrtSceneInput in;
    in.strands = &strands;
    in.radius = 4e-5;
    in.material = &m;
    in.head = &*head;
    in.camera = capture::Camera::LookAt("c", 160, 120, Vec3d(0, 1.6, 1.2), Vec3d(0, 1.6, 0), Vec3d(0, 1, 0), 35);
    in.lights = {{"key", Vec3d(0.5, 2.2, 1.0), Vec3d(3, 3, 3)}, {"rim", Vec3d(-0.4, 2.0, -1.0), Vec3d(1, 0.8, 0.6)}};
    fs::path file = fs::path(GROOMLIGHT_TEST_OUTPUT) / "pbrt_export" / "sintel.pbrt";
    fs::create_directories(file.parent_path());
    auto report = WritePbrtScene(file, in, 4);
    ASSERT_TRUE(report.ok()) << report.status();

    PbrtParse parse = ParsePbrtScene(ReadText(file));
    for (const std::string& e : parse.errors) ADD_FAILURE() << e;
    // Materials: at most the 4 asked; the two colours found, each strand within 2 % of its own.
    std::map<std::string, const PbrtStatement*> materials;
    for (const PbrtStatement& st : parse.statements)
        if (st.directive == "MakeNamedMaterial") materials[st.kind] = &st;
    EXPECT_GE(materials.size(), 2u);
    EXPECT_LE(materials.size(), 4u);
    EXPECT_EQ(report->materials, int(materials.size()));
    EXPECT_LT(report->max_sigma_a_error, 0.02);
    for (const auto& [name, st] : materials) {
        EXPECT_FLOAT_EQ(float(st->Find("beta_m")->numbers[0]), 0.27f);
        EXPECT_FLOAT_EQ(float(st->Find("beta_n")->numbers[0]), 0.41f);
        EXPECT_FLOAT_EQ(float(st->Find("eta")->numbers[0]), 1.56f);
    }
    // Curves: one per strand, in order within each material; every strand point is a control
    // point (every third), the thirds lie on the segments, and the sigma_a is the strand's.
    std::string current;
    size_t curves = 0;
    std::vector<bool> matched(strands.num_strands(), false);
    for (const PbrtStatement& st : parse.statements) {
        if (st.directive == "NamedMaterial") current = st.kind;
        if (st.directive != "Shape" || st.kind != "curve") continue;
        ++curves;
        const std::vector<double>& P = st.Find("P")->numbers;
        EXPECT_DOUBLE_EQ(st.Find("width")->numbers[0], 8e-5);
        // Find the strand by its root (roots of distinct strands differ).
        size_t found = strands.num_strands();
        for (size_t s = 0; s < strands.num_strands() && found == strands.num_strands(); ++s) {
            const Vec3f& r = strands.points[strands.offsets[s]];
            if (!matched[s] && std::abs(P[0] - r.x) < 1e-7 && std::abs(P[1] - r.y) < 1e-7 &&
                std::abs(P[2] - r.z) < 1e-7)
                found = s;
        }
        ASSERT_LT(found, strands.num_strands()) << "a curve with no strand";
        matched[found] = true;
        ASSERT_EQ(P.size() / 3, 3 * (strands.strand_size(found) - 1) + 1);
        for (uint32_t k = 0; k < strands.strand_size(found); ++k) {
            const Vec3f& q = strands.points[strands.offsets[found] + k];
            EXPECT_NEAR(P[9 * k], q.x, 1e-6);
            EXPECT_NEAR(P[9 * k + 1], q.y, 1e-6);
            EXPECT_NEAR(P[9 * k + 2], q.z, 1e-6);
        }
        const std::vector<double>& sa = materials.at(current)->Find("sigma_a")->numbers;
        Vec3f want = found % 3 == 0 ? blond : dark;
        EXPECT_NEAR(sa[0], want.x, 0.02 * want.x) << found;
        EXPECT_NEAR(sa[2], want.z, 0.02 * want.z) << found;
    }
    EXPECT_EQ(curves, strands.num_strands());
    EXPECT_EQ(report->strands, strands.num_strands());
    size_t lights = 0, meshes = 0;
    for (const PbrtStatement& st : parse.statements) {
        lights += st.directive == "LightSource";
        meshes += st.directive == "Shape" && st.kind == "trianglemesh";
    }
    EXPECT_EQ(lights, 2u);
    EXPECT_EQ(meshes, 1u);
}

// A head with an albedo texture: an imagemap texture feeds the diffuse reflectance, and the
// mesh carries its UVs, one pair per vertex, as read.
TEST(PbrtExport, ATexturedHeadCarriesItsImageAndUvs) {
    auto head = geometry::ReadHeadMesh(kData / "sintel/head.obj");
    ASSERT_TRUE(head.ok() && head->has_uvs()) << head.status();
    geometry::StrandSet strands =
        geometry::SubsampleStrands(*geometry::ReadStrands(kData / "sintel/sintel_hair_16pt.tfx"), 5, 3);
    render::HairMaterial m;
    PbrtSceneInput in;
    in.strands = &strands;
    in.material = &m;
    in.head = &*head;
    in.head_albedo_texture = "/captures/x/head_albedo.exr";
    fs::path file = fs::path(GROOMLIGHT_TEST_OUTPUT) / "pbrt_export" / "textured.pbrt";
    fs::create_directories(file.parent_path());
    ASSERT_TRUE(WritePbrtScene(file, in, 1).ok());
    PbrtParse parse = ParsePbrtScene(ReadText(file));
    for (const std::string& e : parse.errors) ADD_FAILURE() << e;
    bool texture = false, textured_material = false;
    for (const PbrtStatement& st : parse.statements) {
        if (st.directive == "Texture" && st.Find("filename"))
            texture = st.Find("filename")->strings == std::vector<std::string>{"/captures/x/head_albedo.exr"};
        if (st.directive == "Material" && st.kind == "diffuse" && st.Find("reflectance"))
            textured_material = st.Find("reflectance")->type == "texture" &&
                st.Find("reflectance")->strings == std::vector<std::string>{"head_albedo"};
        if (st.directive != "Shape" || st.kind != "trianglemesh") continue;
        const PbrtParameter* uv = st.Find("uv");
        ASSERT_NE(uv, nullptr);
        ASSERT_EQ(uv->numbers.size(), 2 * head->uvs.size());
        EXPECT_NEAR(uv->numbers[2], head->uvs[1].x, 1e-6);
        EXPECT_NEAR(uv->numbers[3], head->uvs[1].y, 1e-6);
    }
    EXPECT_TRUE(texture);
    EXPECT_TRUE(textured_material);
}

TEST(PbrtExport, OneMaterialHoldsTheGeometricMean) {
    AbsorptionGroups g = GroupAbsorption({Vec3d(1, 2, 4), Vec3d(4, 8, 1)}, 1);
    ASSERT_EQ(g.sigma_a.size(), 1u);
    EXPECT_NEAR(g.sigma_a[0].x, 2, 1e-9);
    EXPECT_NEAR(g.sigma_a[0].y, 4, 1e-9);
    EXPECT_NEAR(g.sigma_a[0].z, 2, 1e-9);
    AbsorptionGroups two = GroupAbsorption({Vec3d(1, 1, 1), Vec3d(9, 9, 9), Vec3d(1.1, 1, 1), Vec3d(9, 9, 9.2)}, 2);
    ASSERT_EQ(two.sigma_a.size(), 2u);
    EXPECT_EQ(two.group_of_strand[0], two.group_of_strand[2]);
    EXPECT_EQ(two.group_of_strand[1], two.group_of_strand[3]);
    EXPECT_NE(two.group_of_strand[0], two.group_of_strand[1]);
}

TEST(PbrtSceneParser, RejectsWhatTheFormatForbids) {
    const std::string ok =
        "Camera \"perspective\" \"float fov\" [ 40 ]\nWorldBegin\n"
        "MakeNamedMaterial \"h\" \"string type\" [ \"hair\" ] \"float beta_m\" 0.3\n"
        "AttributeBegin\nNamedMaterial \"h\"\n"
        "Shape \"curve\" \"string type\" \"cylinder\" \"point3 P\" [ 0 0 0 1 0 0 2 0 0 3 0 0 ] \"float width\" [ 0.1 "
        "]\n"
        "AttributeEnd\n";
    EXPECT_TRUE(ParsePbrtScene(ok).errors.empty());
    auto rejects = [&](const std::string& text, const std::string& why) {
        PbrtParse p = ParsePbrtScene(text);
        EXPECT_FALSE(p.errors.empty()) << why;
    };
    auto replace = [&](std::string from, std::string to) {
        std::string s = ok;
        s.replace(s.find(from), from.size(), to);
        return s;
    };
    rejects(replace("3 0 0 ] \"float width\"", "3 0 0 4 0 0 ] \"float width\""),
            "5 Bezier control points for degree 3");
    rejects(replace("1 0 0 2 0 0 3 0 0", "1 0 0 2 0"), "P not in triples");
    rejects(replace("\"float beta_m\" 0.3", "\"float beta_m\" 1.5"), "beta_m outside [0.01, 1]");
    rejects(replace("\"float beta_m\"", "\"float shine\""), "unknown hair parameter");
    rejects(replace("NamedMaterial \"h\"", "NamedMaterial \"x\""), "a material never made");
    rejects(replace("WorldBegin\n", ""), "shapes before WorldBegin");
    rejects(replace("AttributeEnd\n", ""), "unbalanced AttributeBegin");
    rejects(replace("\"string type\" \"cylinder\"", "\"string type\" \"tube\""), "unknown curve type");
    rejects(replace("\"float width\" [ 0.1 ]", "\"floot width\" [ 0.1 ]"), "unknown parameter type");
    rejects(replace("Camera", "Camra"), "unknown directive");
    rejects(ok + "Camera \"perspective\"\n", "camera after WorldBegin");
    rejects(replace("[ 40 ]", "[ 40"), "a missing bracket");
}

}  // namespace
}  // namespace groomlight::pbrt
