// Strand file readers and writers (byte layouts: shared/reference/formats.md section 1).
//
// Every reader loads the whole file, checks every count against the file size before it
// allocates, rejects wrong magic, truncation, trailing bytes and NaN/Inf coordinates, and names
// the file, the byte offset and what was expected in its INVALID_ARGUMENT message.
#pragma once

#include <filesystem>

#include "core/base/status.h"
#include "core/geometry/strands.h"

namespace groomlight::geometry {

enum class StrandFormat { kHair, kUscData, kTressFx, kPly };

struct StrandReadOptions {
    /// For PLY point clouds without a `strand` element or edges (GaussianHaircut style):
    /// consecutive points per strand. 0 = not given.
    uint32_t ply_points_per_strand = 0;
};

/// Format from the file extension (.hair, .data, .tfx, .ply); INVALID_ARGUMENT otherwise.
StatusOr<StrandFormat> StrandFormatFromPath(const std::filesystem::path& path);

/// Reads any supported strand file, choosing the format by extension.
StatusOr<StrandSet> ReadStrands(const std::filesystem::path& path, const StrandReadOptions& options = {});
/// ReadStrands, then the file's units (metres per unit) converted to metres.
StatusOr<StrandSet> ReadStrandsInMeters(const std::filesystem::path& path, double scale_to_meters);

/// Writes .hair, .data or .ply (binary little-endian) by extension, atomically.
Status WriteStrands(const StrandSet& set, const std::filesystem::path& path);

// Format-specific entry points operate on bytes already in memory; `label` names the source in
// error messages ("strand file 'x.hair'").
StatusOr<StrandSet> ParseCyHair(const std::vector<uint8_t>& bytes, const std::string& label);
StatusOr<StrandSet> ParseUscData(const std::vector<uint8_t>& bytes, const std::string& label);
StatusOr<StrandSet> ParseTressFx(const std::vector<uint8_t>& bytes, const std::string& label);
StatusOr<StrandSet> ParsePlyStrands(const std::vector<uint8_t>& bytes, const std::string& label,
                                    const StrandReadOptions& options);

std::vector<uint8_t> EncodeCyHair(const StrandSet& set);
std::vector<uint8_t> EncodeUscData(const StrandSet& set);
/// Binary little-endian unless `ascii`.
std::vector<uint8_t> EncodePlyStrands(const StrandSet& set, bool ascii = false);

}  // namespace groomlight::geometry
