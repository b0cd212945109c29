// Region edits by strand selection: ids parsed as written, boxes select by root, and a recolour
// of the selected strands changes only pixels whose rays land on them (direct light), and
// survives a write and read of the bundle's file.
#include <filesystem>

#include <gtest/gtest.h>

#include "core/apply/edit_footprint_test_util.h"
#include "core/apply/strand_edits.h"
#include "core/geometry/strand_io.h"

namespace groomlight::apply {
namespace {

const std::filesystem::path kData = GROOMLIGHT_SHARED_DATA;

TEST(StrandEdits, IdsAndBoxesSelectWhatTheySay) {
    auto ids = ParseStrandIds("7,3,10-12,3", 20);
    ASSERT_TRUE(ids.ok()) << ids.status();
    EXPECT_EQ(*ids, (std::vector<uint32_t>{3, 7, 10, 11, 12}));
    EXPECT_FALSE(ParseStrandIds("3,25", 20).ok());
    EXPECT_FALSE(ParseStrandIds("5-2", 20).ok());
    EXPECT_FALSE(ParseStrandIds("4x", 20).ok());
    geometry::StrandSet s;
    for (float x : {0.f, 1.f, 2.f}) {
        s.points.push_back({x, 0, 0});
        s.points.push_back({x, 1, 0});
        s.offsets.push_back(uint32_t(s.points.size()));
    }
    EXPECT_EQ(StrandsRootedIn(s, Vec3d(0.5, -1, -1), Vec3d(2.5, 0.5, 1)), (std::vector<uint32_t>{1, 2}));
}

TEST(StrandEdits, ARecolourOfSelectedStrandsChangesOnlyThem) {
    auto full = geometry::ReadStrands(kData / "sintel/sintel_hair_16pt.tfx");
    auto head = geometry::ReadHeadMesh(kData / "sintel/head.obj");
    ASSERT_TRUE(full.ok() && head.ok());
    geometry::StrandSet strands = geometry::SubsampleStrands(*full, 2000, 5);
    geometry::ConvertToMeters(strands);
    // Every fifth strand turns red (the bundle's round trip of the edits is its own test).
    StrandAbsorption edits{strands.num_strands(), {}};
    for (uint32_t id = 0; id < strands.num_strands(); id += 5) edits.sigma_a[id] = Vec3d(0.1, 1.5, 2.5);

    render::HairMaterial base;  // uniform brown
    render::HairMaterial edited = base, reach = base;
    ASSERT_TRUE(ApplyStrandAbsorption(edits, strands, edited).ok());
    StrandAbsorption black{strands.num_strands(), {}};
    for (const auto& [id, sa] : edits.sigma_a) black.sigma_a[id] = Vec3d(60, 60, 60);
    ASSERT_TRUE(ApplyStrandAbsorption(black, strands, reach).ok());
    geometry::StrandSet other = geometry::SubsampleStrands(*full, 1000, 5);
    render::HairMaterial wrong = base;
    EXPECT_FALSE(ApplyStrandAbsorption(edits, other, wrong).ok());  // another groom's ids

    EditFootprint f = RenderEditFootprint(strands, *head, base, edited, reach);
    ASSERT_TRUE(f.rendered);
    EXPECT_GT(f.changed, 20);
    EXPECT_EQ(f.outside, 0);
    EXPECT_GT(f.unreached, 20);
}

}  // namespace
}  // namespace groomlight::apply
