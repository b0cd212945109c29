#include <filesystem>

#include <gtest/gtest.h>

#include "core/base/binary_reader.h"
#include "core/base/digest.h"
#include "core/base/rng.h"
#include "core/base/status.h"

namespace groomlight {
namespace {

TEST(BinaryReader, ReportsOffsetOnTruncation) {
    std::vector<uint8_t> bytes = {1, 0, 0, 0, 2, 0};
    BinaryReader reader(bytes, "file 't.bin'");
    auto first = reader.Read<uint32_t>("count");
    ASSERT_TRUE(first.ok());
    EXPECT_EQ(*first, 1u);
    auto second = reader.Read<uint32_t>("points");
    ASSERT_FALSE(second.ok());
    EXPECT_NE(second.status().message().find("byte offset 4"), std::string::npos) << second.status();
    EXPECT_NE(second.status().message().find("t.bin"), std::string::npos);
}

TEST(BinaryReader, ArrayCountCheckedBeforeAllocation) {
    std::vector<uint8_t> bytes(16, 0);
    BinaryReader reader(bytes, "file 'x'");
    std::vector<float> out;
    // A count of 2^40 floats must fail without trying to allocate 4 TiB.
    Status s = reader.ReadArray<float>(size_t{1} << 40, "points", out);
    EXPECT_FALSE(s.ok());
    EXPECT_TRUE(out.empty());
    EXPECT_TRUE(reader.ReadArray<float>(4, "points", out).ok());
    EXPECT_TRUE(reader.ExpectEnd().ok());
}

TEST(BinaryReader, AtomicWriteThenRead) {
    auto dir = std::filesystem::temp_directory_path() / "groomlight_base_test";
    std::filesystem::create_directories(dir);
    std::string text = "hello strands";
    ASSERT_TRUE(WriteFileBytesAtomically(dir / "a.txt", text.data(), text.size()).ok());
    auto bytes = ReadFileBytes(dir / "a.txt");
    ASSERT_TRUE(bytes.ok());
    EXPECT_EQ(std::string(bytes->begin(), bytes->end()), text);
    EXPECT_EQ(ReadFileBytes(dir / "missing").status().code(), absl::StatusCode::kNotFound);
    std::filesystem::remove_all(dir);
}

TEST(Pcg32, SameSeedSameSequenceAndUnitInterval) {
    Pcg32 a(42, 7), b(42, 7), c(43, 7);
    bool differs = false;
    for (int i = 0; i < 1000; ++i) {
        float x = a.NextFloat();
        EXPECT_EQ(x, b.NextFloat());
        EXPECT_GE(x, 0.f);
        EXPECT_LT(x, 1.f);
        differs |= (x != c.NextFloat());
    }
    EXPECT_TRUE(differs);
}

TEST(Status, ExitCodes) {
    EXPECT_EQ(ExitCodeFor(Status()), 0);
    EXPECT_EQ(ExitCodeFor(absl::InvalidArgumentError("x")), 2);
    EXPECT_EQ(ExitCodeFor(absl::NotFoundError("x")), 3);
    EXPECT_EQ(ExitCodeFor(absl::InternalError("x")), 1);
}

}  // namespace
}  // namespace groomlight

TEST(Digest, Sha256KnownVectors) {
    // FIPS 180-2 examples.
    EXPECT_EQ(groomlight::DigestOfBytes("abc").hash,
              "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    EXPECT_EQ(groomlight::DigestOfBytes("").hash, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    groomlight::Sha256 h;
    h.Update("ab");
    h.Update("c");
    EXPECT_EQ(h.HexDigest(), groomlight::DigestOfBytes("abc").hash);
    EXPECT_TRUE(groomlight::IsSha256Hex(groomlight::DigestOfBytes("x").hash));
    EXPECT_FALSE(groomlight::IsSha256Hex("ABC"));
}
