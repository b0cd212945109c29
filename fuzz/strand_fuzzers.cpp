// One fuzz target per strand format, chosen at compile time (GROOMLIGHT_STRAND_FORMAT): every
// reader must bound its work by its input and answer with a status, never crash.
#include <vector>

#include "core/geometry/strand_io.h"
#include "fuzz/fuzz_target.h"

using namespace groomlight::geometry;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::vector<uint8_t> bytes(data, data + size);
#if GROOMLIGHT_STRAND_FORMAT == 0
    (void)ParseCyHair(bytes, "fuzz.hair");
#elif GROOMLIGHT_STRAND_FORMAT == 1
    (void)ParseUscData(bytes, "fuzz.data");
#elif GROOMLIGHT_STRAND_FORMAT == 2
    (void)ParseTressFx(bytes, "fuzz.tfx");
#else
    (void)ParsePlyStrands(bytes, "fuzz.ply", {});
    StrandReadOptions fixed;  // the point-cloud convention too
    fixed.ply_points_per_strand = 3;
    (void)ParsePlyStrands(bytes, "fuzz.ply", fixed);
#endif
    return 0;
}
