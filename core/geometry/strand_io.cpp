#include "core/geometry/strand_io.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/base/strings.h"
#include "core/base/binary_reader.h"
#include "core/base/log.h"

namespace groomlight::geometry {
namespace {

constexpr uint32_t kHairSegmentsBit = 1, kHairPointsBit = 2, kHairThicknessBit = 4, kHairTransparencyBit = 8,
                   kHairColorsBit = 16, kHairUvsBit = 32;

// Rejects NaN/Inf coordinates with the byte offset of the offending float.
Status CheckFinitePoints(const BinaryReader& reader, const std::vector<float>& xyz, size_t first_byte,
                         size_t stride_floats, size_t used_floats) {
    for (size_t i = 0; i < xyz.size(); ++i) {
        if (i % stride_floats >= used_floats) continue;
        if (!std::isfinite(xyz[i])) {
            return reader.ErrorAt(first_byte + 4 * i, "point coordinate", "expected a finite float, found NaN or Inf");
        }
    }
    return Status();
}

void GatherPoints(const std::vector<float>& xyz, size_t stride, StrandSet& set) {
    size_t n = xyz.size() / stride;
    set.points.resize(n);
    for (size_t i = 0; i < n; ++i) { set.points[i] = Vec3f(xyz[stride * i], xyz[stride * i + 1], xyz[stride * i + 2]); }
}

// Headerless variant (formats.md 1.1): hair_count, point_count, uint16 points_per_strand[],
// float xyz[]; recognised only by its exact size identity.
bool LooksLikeHeaderlessHair(const std::vector<uint8_t>& bytes) {
    if (bytes.size() < 8) return false;
    uint32_t h, p;
    std::memcpy(&h, bytes.data(), 4);
    std::memcpy(&p, bytes.data() + 4, 4);
    return h > 0 && 8 + 2ull * h + 12ull * p == bytes.size();
}

StatusOr<StrandSet> ParseHeaderlessHair(const std::vector<uint8_t>& bytes, const std::string& label) {
    BinaryReader r(bytes, label);
    GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t hair_count, r.Read<uint32_t>("hair_count"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t point_count, r.Read<uint32_t>("point_count"));
    std::vector<uint16_t> per_strand;
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(hair_count, "points_per_strand", per_strand));
    StrandSet set;
    uint64_t sum = 0;
    for (uint16_t c : per_strand) {
        sum += c;
        set.offsets.push_back(static_cast<uint32_t>(sum));
    }
    if (sum != point_count) {
        return r.ErrorAt(8, "points_per_strand", StrCat("sum ", sum, " != point_count ", point_count));
    }
    size_t first = r.offset();
    std::vector<float> xyz;
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(3ull * point_count, "points", xyz));
    GROOMLIGHT_RETURN_IF_ERROR(CheckFinitePoints(r, xyz, first, 3, 3));
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
    GatherPoints(xyz, 3, set);
    GROOMLIGHT_RETURN_IF_ERROR(set.Validate(label));
    return set;
}

}  // namespace

StatusOr<StrandFormat> StrandFormatFromPath(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (ext == ".hair") return StrandFormat::kHair;
    if (ext == ".data") return StrandFormat::kUscData;
    if (ext == ".tfx") return StrandFormat::kTressFx;
    if (ext == ".ply") return StrandFormat::kPly;
    return absl::InvalidArgumentError(StrCat("strand file '", path.string(), "': unknown extension '", ext,
                                             "', expected .hair, .data, .tfx or .ply"));
}

StatusOr<StrandSet> ParseCyHair(const std::vector<uint8_t>& bytes, const std::string& label) {
    if (bytes.size() >= 4 && std::memcmp(bytes.data(), "HAIR", 4) != 0 && LooksLikeHeaderlessHair(bytes)) {
        return ParseHeaderlessHair(bytes, label);
    }
    BinaryReader r(bytes, label);
    GROOMLIGHT_RETURN_IF_ERROR(r.Require(128, "header"));
    if (std::memcmp(bytes.data(), "HAIR", 4) != 0) { return r.Error("signature", "expected the 4 bytes \"HAIR\""); }
    GROOMLIGHT_RETURN_IF_ERROR(r.Seek(4, "header"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t hair_count, r.Read<uint32_t>("hair_count"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t point_count, r.Read<uint32_t>("point_count"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t arrays, r.Read<uint32_t>("arrays"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t d_segments, r.Read<uint32_t>("d_segments"));
    GROOMLIGHT_ASSIGN_OR_RETURN(float d_thickness, r.Read<float>("d_thickness"));
    GROOMLIGHT_RETURN_IF_ERROR(r.Seek(128, "header"));
    if (!(arrays & kHairPointsBit)) { return r.ErrorAt(12, "arrays", "the points bit (2) must be set"); }
    if (arrays & ~uint32_t{63}) { return r.ErrorAt(12, "arrays", StrCat("unknown flag bits in ", arrays)); }
    StrandSet set;
    uint64_t sum = 0;
    if (arrays & kHairSegmentsBit) {
        std::vector<uint16_t> segments;
        GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(hair_count, "segments", segments));
        set.offsets.reserve(hair_count + 1);
        for (uint16_t s : segments) {
            sum += uint64_t{s} + 1;
            set.offsets.push_back(static_cast<uint32_t>(std::min<uint64_t>(sum, UINT32_MAX)));
        }
    } else {
        // Every strand has d_segments segments; the product must match point_count exactly, and
        // the file must hold those points before a strand is listed (the header may claim 2^32).
        sum = uint64_t{hair_count} * (uint64_t{d_segments} + 1);
        if (sum == point_count) {
            GROOMLIGHT_RETURN_IF_ERROR(
                r.Require(size_t(std::min<uint64_t>(point_count, SIZE_MAX / 12)) * 12, "points"));
            for (uint32_t i = 1; i <= hair_count; ++i) set.offsets.push_back(i * (d_segments + 1));
        }
    }
    if (sum != point_count) {
        return r.ErrorAt(8, "point_count",
                         StrCat("header says ", point_count, " points, the strands' segment counts give ", sum));
    }
    size_t first = r.offset();
    std::vector<float> xyz;
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(3ull * point_count, "points", xyz));
    GROOMLIGHT_RETURN_IF_ERROR(CheckFinitePoints(r, xyz, first, 3, 3));
    GatherPoints(xyz, 3, set);
    // cyHair's thickness is a diameter (pbrt's cyhair2pbrt uses it as the curve width).
    if (arrays & kHairThicknessBit) {
        std::vector<float> thickness;
        GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(point_count, "thickness", thickness));
        set.radius.resize(point_count);
        for (size_t i = 0; i < point_count; ++i) set.radius[i] = 0.5f * thickness[i];
    } else if (d_thickness != 1.0f) {
        set.radius.assign(point_count, 0.5f * d_thickness);
    }
    if (arrays & kHairTransparencyBit) {
        std::vector<float> transparency;
        GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(point_count, "transparency", transparency));
    }
    if (arrays & kHairColorsBit) {
        std::vector<float> rgb;
        GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(3ull * point_count, "colors", rgb));
        set.color.resize(point_count);
        for (size_t i = 0; i < point_count; ++i) set.color[i] = Vec3f(rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]);
    }
    if (arrays & kHairUvsBit) {
        std::vector<float> uvs;
        GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(2ull * point_count, "uvs", uvs));
    }
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
    GROOMLIGHT_RETURN_IF_ERROR(set.Validate(label));
    return set;
}

std::vector<uint8_t> EncodeCyHair(const StrandSet& set) {
    std::vector<uint8_t> out;
    out.reserve(128 + 2 * set.num_strands() + 16 * set.num_points());
    for (char c : {'H', 'A', 'I', 'R'}) out.push_back(uint8_t(c));
    uint32_t arrays = kHairSegmentsBit | kHairPointsBit;
    if (!set.radius.empty()) arrays |= kHairThicknessBit;
    if (!set.color.empty()) arrays |= kHairColorsBit;
    AppendBytes(out, static_cast<uint32_t>(set.num_strands()));
    AppendBytes(out, static_cast<uint32_t>(set.num_points()));
    AppendBytes(out, arrays);
    AppendBytes(out, uint32_t{0});
    AppendBytes(out, 1.0f);
    AppendBytes(out, 0.0f);
    AppendBytes(out, 1.0f);
    AppendBytes(out, 1.0f);
    AppendBytes(out, 1.0f);
    char info[88] = "groomlight";
    out.insert(out.end(), info, info + 88);
    for (size_t i = 0; i < set.num_strands(); ++i) AppendBytes(out, static_cast<uint16_t>(set.strand_size(i) - 1));
    for (const Vec3f& p : set.points) {
        AppendBytes(out, p.x);
        AppendBytes(out, p.y);
        AppendBytes(out, p.z);
    }
    for (float r : set.radius) AppendBytes(out, 2.f * r);
    for (const Vec3f& c : set.color) {
        AppendBytes(out, c.x);
        AppendBytes(out, c.y);
        AppendBytes(out, c.z);
    }
    return out;
}

StatusOr<StrandSet> ParseUscData(const std::vector<uint8_t>& bytes, const std::string& label) {
    BinaryReader r(bytes, label);
    GROOMLIGHT_ASSIGN_OR_RETURN(int32_t num_strands, r.Read<int32_t>("num_strands"));
    // Each strand needs at least its 4-byte vertex count: bound the count by the size.
    if (num_strands < 0 || static_cast<uint64_t>(num_strands) > r.remaining() / 4) {
        return r.ErrorAt(0, "num_strands",
                         StrCat("header says ", num_strands, " strands, which cannot fit in ", bytes.size(), " bytes"));
    }
    StrandSet set;
    size_t skipped = 0;
    std::vector<float> xyz;
    for (int32_t s = 0; s < num_strands; ++s) {
        size_t count_offset = r.offset();
        GROOMLIGHT_ASSIGN_OR_RETURN(int32_t nv, r.Read<int32_t>(StrCat("strand ", s, " num_vertices")));
        if (nv < 0) {
            return r.ErrorAt(count_offset, StrCat("strand ", s, " num_vertices"),
                             StrCat("expected a non-negative count, found ", nv));
        }
        size_t first = r.offset();
        GROOMLIGHT_RETURN_IF_ERROR(
            r.ReadArray(3ull * static_cast<uint64_t>(nv), StrCat("strand ", s, " vertices"), xyz));
        GROOMLIGHT_RETURN_IF_ERROR(CheckFinitePoints(r, xyz, first, 3, 3));
        if (nv < 2) {  // USC-HairSalon stores 1-vertex strands for empty roots.
            ++skipped;
            continue;
        }
        for (int32_t k = 0; k < nv; ++k) set.points.emplace_back(xyz[3 * k], xyz[3 * k + 1], xyz[3 * k + 2]);
        set.offsets.push_back(static_cast<uint32_t>(set.points.size()));
    }
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
    if (skipped) {
        GetLogger("core.geometry")->info("{}: skipped {} strands with fewer than 2 vertices", label, skipped);
    }
    GROOMLIGHT_RETURN_IF_ERROR(set.Validate(label));
    return set;
}

std::vector<uint8_t> EncodeUscData(const StrandSet& set) {
    std::vector<uint8_t> out;
    out.reserve(4 + 4 * set.num_strands() + 12 * set.num_points());
    AppendBytes(out, static_cast<int32_t>(set.num_strands()));
    for (size_t s = 0; s < set.num_strands(); ++s) {
        AppendBytes(out, static_cast<int32_t>(set.strand_size(s)));
        for (uint32_t k = set.offsets[s]; k < set.offsets[s + 1]; ++k) {
            AppendBytes(out, set.points[k].x);
            AppendBytes(out, set.points[k].y);
            AppendBytes(out, set.points[k].z);
        }
    }
    return out;
}

StatusOr<StrandSet> ParseTressFx(const std::vector<uint8_t>& bytes, const std::string& label) {
    BinaryReader r(bytes, label);
    GROOMLIGHT_ASSIGN_OR_RETURN(float version, r.Read<float>("version"));
    StrandSet set;
    if (version == 4.0f) {
        GROOMLIGHT_RETURN_IF_ERROR(r.Require(160 - 4, "TressFX 4 header"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t strands, r.Read<uint32_t>("numHairStrands"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t per_strand, r.Read<uint32_t>("numVerticesPerStrand"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t pos_offset, r.Read<uint32_t>("offsetVertexPosition"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t uv_offset, r.Read<uint32_t>("offsetStrandUV"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t vuv_offset, r.Read<uint32_t>("offsetVertexUV"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t thick_offset, r.Read<uint32_t>("offsetStrandThickness"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t color_offset, r.Read<uint32_t>("offsetVertexColor"));
        if (per_strand < 2 || per_strand > 1024) {
            return r.ErrorAt(8, "numVerticesPerStrand", StrCat("expected 2..1024, found ", per_strand));
        }
        if (pos_offset < 160) {
            return r.ErrorAt(12, "offsetVertexPosition",
                             StrCat("expected >= 160 (after the header), found ", pos_offset));
        }
        uint64_t points = uint64_t{strands} * per_strand;
        GROOMLIGHT_RETURN_IF_ERROR(r.Seek(pos_offset, "offsetVertexPosition"));
        std::vector<float> xyzw;
        GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(4 * points, "vertex positions (float4)", xyzw));
        GROOMLIGHT_RETURN_IF_ERROR(CheckFinitePoints(r, xyzw, pos_offset, 4, 3));
        size_t end = r.offset();
        GatherPoints(xyzw, 4, set);
        if (uv_offset) {
            GROOMLIGHT_RETURN_IF_ERROR(r.Seek(uv_offset, "offsetStrandUV"));
            std::vector<float> uv;
            GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(2ull * strands, "strand UVs (float2)", uv));
            set.strand_uv.resize(strands);
            for (uint32_t s = 0; s < strands; ++s) set.strand_uv[s] = Vec2f(uv[2 * s], uv[2 * s + 1]);
            end = std::max(end, r.offset());
        }
        if (vuv_offset || thick_offset || color_offset) {
            // Layouts of these arrays are not verified (formats.md 1.4): accept and ignore.
            GetLogger("core.geometry")
                ->warn("{}: ignoring vertex UV / thickness / colour arrays of unverified layout", label);
        } else {
            GROOMLIGHT_RETURN_IF_ERROR(r.Seek(end, "end of data"));
            GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
        }
        for (uint32_t s = 1; s <= strands; ++s) set.offsets.push_back(s * per_strand);
    } else if (version == 3.0f) {
        GROOMLIGHT_RETURN_IF_ERROR(r.Require(296 - 4, "TressFX 3 header"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t strands, r.Read<uint32_t>("numGuideHairStrands"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t per_strand, r.Read<uint32_t>("numVerticesPerStrand"));
        if (per_strand < 2 || per_strand > 1024) {
            return r.ErrorAt(8, "numVerticesPerStrand", StrCat("expected 2..1024, found ", per_strand));
        }
        GROOMLIGHT_RETURN_IF_ERROR(r.Seek(144, "header"));
        GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t vert_offset, r.Read<uint32_t>("verticesOffset"));
        if (vert_offset < 296) {
            return r.ErrorAt(144, "verticesOffset", StrCat("expected >= 296 (after the header), found ", vert_offset));
        }
        uint32_t other[5];
        for (uint32_t& o : other) { GROOMLIGHT_ASSIGN_OR_RETURN(o, r.Read<uint32_t>("array offset")); }
        uint64_t points = uint64_t{strands} * per_strand;
        GROOMLIGHT_RETURN_IF_ERROR(r.Seek(vert_offset, "verticesOffset"));
        std::vector<float> xyz;
        GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(3 * points, "vertices (float3)", xyz));
        GROOMLIGHT_RETURN_IF_ERROR(CheckFinitePoints(r, xyz, vert_offset, 3, 3));
        GatherPoints(xyz, 3, set);
        if (std::any_of(std::begin(other), std::end(other), [](uint32_t o) { return o != 0; })) {
            GetLogger("core.geometry")->warn("{}: ignoring TressFX 3 per-strand/vertex arrays", label);
        } else {
            GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
        }
        for (uint32_t s = 1; s <= strands; ++s) set.offsets.push_back(s * per_strand);
    } else {
        return r.ErrorAt(0, "version", StrCat("expected the float 3.0 or 4.0 (TressFX), found ", version));
    }
    GROOMLIGHT_RETURN_IF_ERROR(set.Validate(label));
    return set;
}

StatusOr<StrandSet> ReadStrandsInMeters(const std::filesystem::path& path, double scale_to_meters) {
    GROOMLIGHT_ASSIGN_OR_RETURN(StrandSet set, ReadStrands(path));
    set.scale_to_meters = scale_to_meters;
    ConvertToMeters(set);
    return set;
}

StatusOr<StrandSet> ReadStrands(const std::filesystem::path& path, const StrandReadOptions& options) {
    GROOMLIGHT_ASSIGN_OR_RETURN(StrandFormat format, StrandFormatFromPath(path));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    std::string label = StrCat("strand file '", path.string(), "'");
    switch (format) {
        case StrandFormat::kHair: return ParseCyHair(bytes, label);
        case StrandFormat::kUscData: return ParseUscData(bytes, label);
        case StrandFormat::kTressFx: return ParseTressFx(bytes, label);
        case StrandFormat::kPly: return ParsePlyStrands(bytes, label, options);
    }
    return absl::InternalError("unreachable strand format");
}

Status WriteStrands(const StrandSet& set, const std::filesystem::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(StrandFormat format, StrandFormatFromPath(path));
    GROOMLIGHT_RETURN_IF_ERROR(set.Validate("strands to write"));
    std::vector<uint8_t> bytes;
    switch (format) {
        case StrandFormat::kHair:
            for (size_t s = 0; s < set.num_strands(); ++s) {
                if (set.strand_size(s) - 1 > 65535) {
                    return absl::InvalidArgumentError(StrCat("'", path.string(), "': strand ", s,
                                                             " has more than 65,535 segments, "
                                                             "which the .hair format cannot store"));
                }
            }
            bytes = EncodeCyHair(set);
            break;
        case StrandFormat::kUscData: bytes = EncodeUscData(set); break;
        case StrandFormat::kPly: bytes = EncodePlyStrands(set); break;
        case StrandFormat::kTressFx:
            return absl::UnimplementedError(StrCat("'", path.string(),
                                                   "': writing TressFX is not supported; "
                                                   "use .hair, .data or .ply"));
    }
    return WriteFileBytesAtomically(path, bytes.data(), bytes.size());
}

}  // namespace groomlight::geometry
