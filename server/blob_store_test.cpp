// The blob store's upload protocol, one step at a time, including the order of events that two
// concurrent uploads of one file under one key can take.
#include "server/blob_store.h"

#include <filesystem>

#include <gtest/gtest.h>

namespace groomlight::server {
namespace {

namespace fs = std::filesystem;

fs::path FreshRoot(const std::string& name) {
    fs::path root = fs::path(GROOMLIGHT_TEST_OUTPUT) / "blob_store" / name;
    fs::remove_all(root);
    fs::create_directories(root);
    return root;
}

// One writer finishes the blob; a latecomer that starts at offset 0 under the same key must not
// open a fresh partial, or a third writer still streaming at a later offset finds the upload
// shrunk under it ("does not continue the upload").
TEST(BlobStore, AKeyCompletedMeanwhileIsNotStartedAgain) {
    BlobStore store(FreshRoot("completed"), 1 << 20);
    ASSERT_TRUE(store.Init().ok());
    const std::string bytes(4096, 'x');
    const ContentDigest d = DigestOfBytes(bytes);
    const std::string key = UploadKey("alice", "upload-1_" + d.hash);
    ASSERT_TRUE(store.Append(key, d, 0, bytes.substr(0, 2048)).ok());
    ASSERT_TRUE(store.Append(key, d, 2048, bytes.substr(2048)).ok());
    ASSERT_TRUE(store.Finish(key, d).ok());
    ASSERT_TRUE(store.Has(d));
    auto latecomer = store.Append(key, d, 0, bytes.substr(0, 1024));
    EXPECT_TRUE(absl::IsAlreadyExists(latecomer.status())) << latecomer.status();
    EXPECT_EQ(store.Committed(key), 0) << "no partial started again";
    auto streaming = store.Append(key, d, 2048, bytes.substr(2048, 1024));
    EXPECT_TRUE(absl::IsAlreadyExists(streaming.status())) << streaming.status();
    EXPECT_TRUE(store.Finish(key, d).ok()) << "a concurrent finish succeeds";
}

TEST(BlobStore, OverlappingWritersMustAgreeAndGapsAreRefused) {
    BlobStore store(FreshRoot("overlap"), 1 << 20);
    ASSERT_TRUE(store.Init().ok());
    const std::string bytes = "0123456789abcdef";
    const ContentDigest d = DigestOfBytes(bytes);
    const std::string key = UploadKey("bob", "u_" + d.hash);
    ASSERT_EQ(*store.Append(key, d, 0, bytes.substr(0, 8)), 8);
    EXPECT_EQ(*store.Append(key, d, 4, bytes.substr(4, 8)), 12) << "the overlap is skipped";
    EXPECT_TRUE(absl::IsInvalidArgument(store.Append(key, d, 2, "XY").status())) << "different bytes";
    EXPECT_TRUE(absl::IsInvalidArgument(store.Append(key, d, 14, "ef").status())) << "a gap";
    ASSERT_EQ(*store.Append(key, d, 12, bytes.substr(12)), 16);
    ASSERT_TRUE(store.Finish(key, d).ok());
    EXPECT_TRUE(store.Has(d));
}

}  // namespace
}  // namespace groomlight::server
