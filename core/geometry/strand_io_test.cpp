#include "core/geometry/strand_io.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <fstream>
#include <filesystem>

#include <gtest/gtest.h>
#include <sys/stat.h>

#include "core/base/binary_reader.h"
#include "core/geometry/head_mesh.h"

namespace groomlight::geometry {
namespace {

const std::filesystem::path kData = GROOMLIGHT_SHARED_DATA;

std::filesystem::path TempDir() {
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "strand_io";
    std::filesystem::create_directories(dir);
    return dir;
}

void ExpectRejectedWithOffset(const StatusOr<StrandSet>& result, const std::string& why) {
    ASSERT_FALSE(result.ok()) << why;
    EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument) << why;
    EXPECT_NE(result.status().message().find("byte offset"), std::string::npos) << why << ": " << result.status();
}

StrandSet Wavy(size_t strands, bool with_radius) {
    StrandSet set;
    for (size_t s = 0; s < strands; ++s) {
        std::vector<Vec3f> pts;
        std::vector<float> radii;
        size_t n = 2 + s % 7;
        for (size_t k = 0; k < n; ++k) {
            pts.emplace_back(0.01f * s + 0.001f * std::sin(float(k)), 0.1f * k, 0.3f * std::cos(0.1f * s));
            radii.push_back(1e-4f * (1 + k));
        }
        set.AddStrand(pts, with_radius ? &radii : nullptr);
    }
    return set;
}

TEST(StrandIo, SintelTressFx4) {
    auto set = ReadStrands(kData / "sintel/sintel_hair_16pt.tfx");
    ASSERT_TRUE(set.ok()) << set.status();
    StrandStats st = ComputeStats(*set);
    EXPECT_EQ(st.strands, 11400u);
    EXPECT_EQ(st.points, 11400u * 16);
    EXPECT_EQ(st.min_points, 16u);
    EXPECT_EQ(st.max_points, 16u);
    EXPECT_NEAR(st.bbox_min.x, -0.116, 0.002);
    EXPECT_NEAR(st.bbox_max.x, 0.103, 0.002);
    EXPECT_NEAR(st.bbox_min.y, 1.396, 0.002);
    EXPECT_NEAR(st.bbox_max.y, 1.675, 0.002);
    EXPECT_NEAR(st.bbox_min.z, -0.130, 0.002);
    EXPECT_NEAR(st.bbox_max.z, 0.133, 0.002);
    EXPECT_NEAR(st.mean_length, 0.103, 0.002);
}

TEST(StrandIo, SintelLite) {
    auto set = ReadStrands(kData / "sintel_lite/sintel_lite_hair.tfx");
    ASSERT_TRUE(set.ok()) << set.status();
    EXPECT_EQ(set->num_strands(), 228u);
    EXPECT_EQ(set->num_points(), 228u * 32);
}

TEST(StrandIo, RatboyWithStrandUvs) {
    auto set = ReadStrands(kData / "ratboy/mohawk.tfx");
    ASSERT_TRUE(set.ok()) << set.status();
    EXPECT_EQ(set->num_strands(), 2226u);
    EXPECT_EQ(set->num_points(), 2226u * 32);
    EXPECT_EQ(set->strand_uv.size(), 2226u);
}

TEST(StrandIo, PonytailTressFx3) {
    const std::pair<const char*, size_t> parts[] = {
        {"back.tfx", 517}, {"front_top.tfx", 969}, {"side.tfx", 3066}, {"tail.tfx", 255}};
    for (auto [name, strands] : parts) {
        auto set = ReadStrands(kData / "ponytail" / name);
        ASSERT_TRUE(set.ok()) << name << ": " << set.status();
        EXPECT_EQ(set->num_strands(), strands) << name;
        EXPECT_EQ(set->num_points(), strands * 16) << name;
    }
}

TEST(StrandIo, HairAndDataRoundTrip) {
    StrandSet original = Wavy(50, true);
    auto dir = TempDir();
    ASSERT_TRUE(WriteStrands(original, dir / "a.hair").ok());
    auto hair = ReadStrands(dir / "a.hair");
    ASSERT_TRUE(hair.ok()) << hair.status();
    EXPECT_EQ(hair->offsets, original.offsets);
    EXPECT_EQ(hair->points, original.points);
    EXPECT_EQ(hair->radius, original.radius);
    // .hair -> .data -> .hair keeps geometry exactly (.data has no radius).
    ASSERT_TRUE(WriteStrands(*hair, dir / "b.data").ok());
    auto data = ReadStrands(dir / "b.data");
    ASSERT_TRUE(data.ok()) << data.status();
    EXPECT_EQ(data->offsets, original.offsets);
    EXPECT_EQ(data->points, original.points);
    ASSERT_TRUE(WriteStrands(*data, dir / "c.hair").ok());
    auto back = ReadStrands(dir / "c.hair");
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(back->points, original.points);
    // Sizes match the layout identities of formats.md.
    EXPECT_EQ(std::filesystem::file_size(dir / "b.data"), 4 + 4 * 50 + 12 * original.num_points());
}

TEST(StrandIo, SintelThroughHairAndData) {
    auto tfx = ReadStrands(kData / "sintel/sintel_hair_16pt.tfx");
    ASSERT_TRUE(tfx.ok());
    auto dir = TempDir();
    ASSERT_TRUE(WriteStrands(*tfx, dir / "sintel.hair").ok());
    EXPECT_EQ(std::filesystem::file_size(dir / "sintel.hair"), 128 + 2 * 11400 + 12 * 11400 * 16);
    auto hair = ReadStrands(dir / "sintel.hair");
    ASSERT_TRUE(hair.ok());
    EXPECT_EQ(hair->points, tfx->points);
}

TEST(StrandIo, PlyBinaryAndAsciiRoundTrip) {
    StrandSet original = Wavy(20, true);
    auto dir = TempDir();
    ASSERT_TRUE(WriteStrands(original, dir / "s.ply").ok());
    auto bin = ReadStrands(dir / "s.ply");
    ASSERT_TRUE(bin.ok()) << bin.status();
    EXPECT_EQ(bin->offsets, original.offsets);
    EXPECT_EQ(bin->points, original.points);
    EXPECT_EQ(bin->radius, original.radius);
    std::vector<uint8_t> ascii = EncodePlyStrands(original, true);
    auto text = ParsePlyStrands(ascii, "ascii ply", {});
    ASSERT_TRUE(text.ok()) << text.status();
    EXPECT_EQ(text->offsets, original.offsets);
    EXPECT_EQ(text->points, original.points);
}

TEST(StrandIo, PlyFixedLengthAndEdges) {
    std::string cloud =
        "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 0\n0 1 0\n0 2 0\n1 0 0\n1 1 0\n1 2 0\n";
    std::vector<uint8_t> bytes(cloud.begin(), cloud.end());
    EXPECT_FALSE(ParsePlyStrands(bytes, "cloud", {}).ok());
    StrandReadOptions opt;
    opt.ply_points_per_strand = 3;
    auto fixed = ParsePlyStrands(bytes, "cloud", opt);
    ASSERT_TRUE(fixed.ok()) << fixed.status();
    EXPECT_EQ(fixed->num_strands(), 2u);
    std::string edges = cloud.substr(0, cloud.find("end_header")) +
        "element edge 4\nproperty int vertex1\nproperty int vertex2\nend_header\n"
        "0 0 0\n0 1 0\n0 2 0\n1 0 0\n1 1 0\n1 2 0\n1 0\n1 2\n3 4\n5 4\n";
    std::vector<uint8_t> eb(edges.begin(), edges.end());
    auto lines = ParsePlyStrands(eb, "edges", {});
    ASSERT_TRUE(lines.ok()) << lines.status();
    ASSERT_EQ(lines->num_strands(), 2u);
    EXPECT_EQ(lines->points[1], Vec3f(0, 1, 0));
    EXPECT_EQ(lines->points[2], Vec3f(0, 2, 0));
}

// Corruptions of every format: truncation, oversized counts, NaN and wrong magic.
TEST(StrandIo, CorruptHairRejected) {
    std::vector<uint8_t> good = EncodeCyHair(Wavy(10, false));
    ASSERT_TRUE(ParseCyHair(good, "ok").ok());
    auto truncated = good;
    truncated.resize(good.size() - 5);
    ExpectRejectedWithOffset(ParseCyHair(truncated, "t"), "truncated");
    auto magic = good;
    magic[0] = 'X';
    ExpectRejectedWithOffset(ParseCyHair(magic, "m"), "magic");
    auto huge = good;
    uint32_t big = 0x7fffffff;
    std::memcpy(huge.data() + 4, &big, 4);  // hair_count
    ExpectRejectedWithOffset(ParseCyHair(huge, "h"), "oversized count");
    auto nan = good;
    float qnan = NAN;
    std::memcpy(nan.data() + 128 + 2 * 10 + 4, &qnan, 4);
    auto r = ParseCyHair(nan, "n");
    ExpectRejectedWithOffset(r, "nan");
    EXPECT_NE(r.status().message().find(std::to_string(128 + 20 + 4)), std::string::npos) << r.status();
    auto trailing = good;
    trailing.push_back(0);
    ExpectRejectedWithOffset(ParseCyHair(trailing, "x"), "trailing");
}

TEST(StrandIo, CorruptDataRejected) {
    std::vector<uint8_t> good = EncodeUscData(Wavy(10, false));
    ASSERT_TRUE(ParseUscData(good, "ok").ok());
    auto truncated = good;
    truncated.resize(good.size() - 3);
    ExpectRejectedWithOffset(ParseUscData(truncated, "t"), "truncated");
    auto huge = good;
    int32_t big = 1 << 30;
    std::memcpy(huge.data(), &big, 4);
    ExpectRejectedWithOffset(ParseUscData(huge, "h"), "oversized strands");
    auto huge_vertices = good;
    std::memcpy(huge_vertices.data() + 4, &big, 4);
    ExpectRejectedWithOffset(ParseUscData(huge_vertices, "v"), "oversized vertices");
    auto nan = good;
    float qnan = NAN;
    std::memcpy(nan.data() + 8, &qnan, 4);
    ExpectRejectedWithOffset(ParseUscData(nan, "n"), "nan");
    // .data has no magic: a file of random bytes fails the walk.
    std::vector<uint8_t> junk(37, 0xAB);
    ExpectRejectedWithOffset(ParseUscData(junk, "j"), "junk");
}

TEST(StrandIo, CorruptTressFxRejected) {
    auto bytes = ReadFileBytes(kData / "sintel_lite/sintel_lite_hair.tfx");
    ASSERT_TRUE(bytes.ok());
    auto truncated = *bytes;
    truncated.resize(bytes->size() - 16);
    ExpectRejectedWithOffset(ParseTressFx(truncated, "t"), "truncated");
    auto magic = *bytes;
    float v = 7.0f;
    std::memcpy(magic.data(), &v, 4);
    ExpectRejectedWithOffset(ParseTressFx(magic, "m"), "version");
    auto huge = *bytes;
    uint32_t big = 0xfffffff0u;
    std::memcpy(huge.data() + 4, &big, 4);
    ExpectRejectedWithOffset(ParseTressFx(huge, "h"), "oversized");
    auto nan = *bytes;
    float qnan = NAN;
    std::memcpy(nan.data() + 160 + 16 * 5, &qnan, 4);
    ExpectRejectedWithOffset(ParseTressFx(nan, "n"), "nan");
    auto header_only = *bytes;
    header_only.resize(100);
    ExpectRejectedWithOffset(ParseTressFx(header_only, "short"), "short header");
    // TressFX 3: ponytail tail.
    auto v3 = ReadFileBytes(kData / "ponytail/tail.tfx");
    ASSERT_TRUE(v3.ok());
    auto v3t = *v3;
    v3t.resize(v3->size() - 1);
    ExpectRejectedWithOffset(ParseTressFx(v3t, "t3"), "v3 truncated");
    auto v3h = *v3;
    std::memcpy(v3h.data() + 4, &big, 4);
    ExpectRejectedWithOffset(ParseTressFx(v3h, "h3"), "v3 oversized");
}

// A 128-byte header claiming 2^32 - 1 strands of default segments once made the reader list
// every strand (minutes, then out of memory) before it found the file holds no points.
TEST(StrandIo, CyHairDefaultSegmentsPastTheFileRejectedAtOnce) {
    std::vector<uint8_t> bytes(128, 0);
    std::memcpy(bytes.data(), "HAIR", 4);
    const uint32_t huge = 0xffffffffu, arrays = 2;  // the points bit alone: every strand has d_segments
    std::memcpy(bytes.data() + 4, &huge, 4);
    std::memcpy(bytes.data() + 8, &huge, 4);
    std::memcpy(bytes.data() + 12, &arrays, 4);
    auto result = ParseCyHair(bytes, "huge");
    ExpectRejectedWithOffset(result, "points");
    EXPECT_NE(result.status().message().find("points"), std::string::npos) << result.status();
}

// Offsets that point past the end once made the reader copy from outside the buffer.
TEST(StrandIo, TressFxOffsetsPastTheEndRejected) {
    auto bytes = ReadFileBytes(kData / "sintel_lite/sintel_lite_hair.tfx");
    ASSERT_TRUE(bytes.ok());
    const std::pair<size_t, const char*> fields[] = {{12, "offsetVertexPosition"}, {16, "offsetStrandUV"}};
    for (const auto& [at, name] : fields) {
        for (uint32_t offset : {uint32_t(bytes->size() + 1), 0x7fffffffu, 0xffffffffu}) {
            auto bad = *bytes;
            std::memcpy(bad.data() + at, &offset, 4);
            auto result = ParseTressFx(bad, "past");
            ExpectRejectedWithOffset(result, name);
            EXPECT_NE(result.status().message().find(name), std::string::npos) << result.status();
        }
    }
    auto v3 = ReadFileBytes(kData / "ponytail/tail.tfx");
    ASSERT_TRUE(v3.ok());
    auto bad = *v3;
    uint32_t offset = 0xfffffff0u;
    std::memcpy(bad.data() + 144, &offset, 4);
    auto result = ParseTressFx(bad, "past3");
    ExpectRejectedWithOffset(result, "v3 verticesOffset");
    EXPECT_NE(result.status().message().find("verticesOffset"), std::string::npos) << result.status();
}

// An element with no properties and a huge count once spun for minutes.
TEST(StrandIo, PlyElementWithoutPropertiesRejected) {
    for (const char* format : {"binary_little_endian", "ascii"}) {
        std::string text = std::string("ply\nformat ") + format +
            " 1.0\nelement vertex 4000000000\nelement strand 1\nproperty int nsegs\nend_header\n";
        auto result = ParsePlyStrands(std::vector<uint8_t>(text.begin(), text.end()), "empty", {});
        ExpectRejectedWithOffset(result, format);
        EXPECT_NE(result.status().message().find("element 'vertex'"), std::string::npos) << result.status();
    }
}

// Reading a FIFO would block for ever, a device would never end: only regular files are read.
TEST(StrandIo, OnlyRegularFilesAreRead) {
    auto fifo = TempDir() / "fifo.hair";
    std::filesystem::remove(fifo);
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    auto result = ReadStrands(fifo);
    ASSERT_FALSE(result.ok());
    EXPECT_NE(result.status().message().find("is not a regular file"), std::string::npos) << result.status();
    auto device = ReadFileBytes("/dev/zero");
    EXPECT_NE(device.status().message().find("is not a regular file"), std::string::npos) << device.status();
    auto small = TempDir() / "small.bin";
    std::ofstream(small) << "0123456789";
    auto limited = ReadFileBytes(small, 4);
    EXPECT_EQ(limited.status().code(), absl::StatusCode::kResourceExhausted) << limited.status();
    std::filesystem::remove(fifo);
}

TEST(StrandIo, CorruptPlyRejected) {
    std::vector<uint8_t> good = EncodePlyStrands(Wavy(5, false));
    ASSERT_TRUE(ParsePlyStrands(good, "ok", {}).ok());
    auto truncated = good;
    truncated.resize(good.size() - 3);
    ExpectRejectedWithOffset(ParsePlyStrands(truncated, "t", {}), "truncated");
    auto magic = good;
    magic[0] = 'q';
    ExpectRejectedWithOffset(ParsePlyStrands(magic, "m", {}), "magic");
    std::string text(good.begin(), good.end());
    std::string huge = text;
    size_t at = huge.find("element vertex ");
    huge.replace(at, huge.find('\n', at) - at, "element vertex 4000000000");
    ExpectRejectedWithOffset(ParsePlyStrands(std::vector<uint8_t>(huge.begin(), huge.end()), "h", {}), "oversized");
    auto nan = good;
    float qnan = NAN;
    size_t body = text.find("end_header\n") + 11;
    std::memcpy(nan.data() + body + 4, &qnan, 4);
    ExpectRejectedWithOffset(ParsePlyStrands(nan, "n", {}), "nan");
}

TEST(StrandIo, UnknownExtensionAndMissingFile) {
    EXPECT_EQ(ReadStrands("x.obj").status().code(), absl::StatusCode::kInvalidArgument);
    auto missing = ReadStrands("/nonexistent/hair.hair");
    EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
    EXPECT_NE(missing.status().message().find("/nonexistent/hair.hair"), std::string::npos);
}

}  // namespace
}  // namespace groomlight::geometry

namespace groomlight::geometry {
namespace {

size_t UniquePositions(const HeadMesh& mesh) {
    std::vector<std::array<float, 3>> p;
    for (const Vec3f& v : mesh.positions) p.push_back({v.x, v.y, v.z});
    std::sort(p.begin(), p.end());
    return size_t(std::unique(p.begin(), p.end()) - p.begin());
}

TEST(HeadMeshIo, EveryHeadInSharedData) {
    struct Case {
        const char* path;
        size_t vertices, triangles;
        bool uvs;
    };
    const Case cases[] = {{"sintel/head.obj", 3046, 5952, true},
                          {"sintel/head_collider.obj", 341, 678, false},
                          {"sintel_lite/head.obj", 3046, 5952, false}};
    for (const Case& c : cases) {
        auto mesh = ReadHeadMesh(kData / c.path);
        ASSERT_TRUE(mesh.ok()) << c.path << ": " << mesh.status();
        EXPECT_EQ(mesh->triangles.size(), c.triangles) << c.path;
        EXPECT_EQ(UniquePositions(*mesh), c.vertices) << c.path;
        EXPECT_EQ(mesh->has_uvs(), c.uvs) << c.path;
    }
    auto missing = ReadHeadMesh(kData / "sintel/nope.obj");
    EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
    auto dir = TempDir();
    std::ofstream(dir / "bad.obj") << "v 0 0 0\nthis is not obj\n";
    EXPECT_FALSE(ReadHeadMesh(dir / "bad.obj").ok());
    std::ofstream(dir / "bad_index.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n";
    EXPECT_FALSE(ReadHeadMesh(dir / "bad_index.obj").ok());
}

// A mesh's references (an OBJ's material library) are opened only where they are regular files
// inside the mesh's folder. Both libraries here are FIFOs with no writer: opening either would
// block this test until its timeout, so returning at all shows neither was opened.
TEST(HeadMeshIo, ReferencesOutsideTheFolderAreNotOpened) {
    auto dir = TempDir() / "confined";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir / "mesh");
    ASSERT_EQ(::mkfifo((dir / "outside.mtl").c_str(), 0600), 0);
    ASSERT_EQ(::mkfifo((dir / "mesh" / "inside.mtl").c_str(), 0600), 0);
    const char* tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    std::ofstream(dir / "mesh" / "out.obj") << "mtllib ../outside.mtl\n" << tri;
    std::ofstream(dir / "mesh" / "abs.obj") << "mtllib " << (dir / "outside.mtl").string() << "\n" << tri;
    std::ofstream(dir / "mesh" / "in.obj") << "mtllib inside.mtl\n" << tri;
    for (const char* name : {"out.obj", "abs.obj", "in.obj"}) {
        auto mesh = ReadHeadMesh(dir / "mesh" / name);
        ASSERT_TRUE(mesh.ok()) << name << ": " << mesh.status();  // a missing library is not fatal
        EXPECT_EQ(mesh->triangles.size(), 1u) << name;
    }
}

}  // namespace
}  // namespace groomlight::geometry
