// Strand PLY (formats.md 1.6): hairutil's vertex + strand(nsegs) convention, fixed-length point
// clouds (points per strand given by the caller) and polylines recovered from an edge element.
// ASCII and binary (little- and big-endian) bodies.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>

#include "core/base/strings.h"

#include "core/base/binary_reader.h"
#include "core/geometry/strand_io.h"

namespace groomlight::geometry {
namespace {

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

size_t TypeSize(PlyType t) {
    switch (t) {
        case PlyType::kInt8:
        case PlyType::kUint8: return 1;
        case PlyType::kInt16:
        case PlyType::kUint16: return 2;
        case PlyType::kInt32:
        case PlyType::kUint32:
        case PlyType::kFloat32: return 4;
        case PlyType::kFloat64: return 8;
    }
    return 0;
}

bool ParseType(std::string_view name, PlyType& t) {
    static const std::map<std::string_view, PlyType> kTypes = {
        {"char", PlyType::kInt8},      {"int8", PlyType::kInt8},       {"uchar", PlyType::kUint8},
        {"uint8", PlyType::kUint8},    {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
        {"ushort", PlyType::kUint16},  {"uint16", PlyType::kUint16},   {"int", PlyType::kInt32},
        {"int32", PlyType::kInt32},    {"uint", PlyType::kUint32},     {"uint32", PlyType::kUint32},
        {"float", PlyType::kFloat32},  {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
        {"float64", PlyType::kFloat64}};
    auto it = kTypes.find(name);
    if (it == kTypes.end()) return false;
    t = it->second;
    return true;
}

struct PlyProperty {
    std::string name;
    PlyType type = PlyType::kFloat32;
    bool is_list = false;
    PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
    std::string name;
    uint64_t count = 0;
    std::vector<PlyProperty> properties;
    std::vector<std::vector<double>> columns;  // scalar properties only; lists are skipped
};

enum class PlyEncoding { kAscii, kBinaryLittle, kBinaryBig };

class PlyBodyReader {
public:
    PlyBodyReader(const std::vector<uint8_t>& bytes, size_t offset, PlyEncoding enc, const std::string& label)
        : bytes_(bytes), offset_(offset), enc_(enc), reader_(bytes, label) {}

    StatusOr<double> Next(PlyType type, std::string_view what) {
        if (enc_ == PlyEncoding::kAscii) return NextToken(what);
        size_t n = TypeSize(type);
        if (offset_ + n > bytes_.size()) {
            return reader_.ErrorAt(offset_, what,
                                   StrCat("expected ", n, " bytes, but the file ends at byte ", bytes_.size()));
        }
        uint8_t buf[8];
        std::memcpy(buf, bytes_.data() + offset_, n);
        if (enc_ == PlyEncoding::kBinaryBig) std::reverse(buf, buf + n);
        offset_ += n;
        switch (type) {
            case PlyType::kInt8: {
                int8_t v;
                std::memcpy(&v, buf, 1);
                return v;
            }
            case PlyType::kUint8: return buf[0];
            case PlyType::kInt16: {
                int16_t v;
                std::memcpy(&v, buf, 2);
                return v;
            }
            case PlyType::kUint16: {
                uint16_t v;
                std::memcpy(&v, buf, 2);
                return v;
            }
            case PlyType::kInt32: {
                int32_t v;
                std::memcpy(&v, buf, 4);
                return v;
            }
            case PlyType::kUint32: {
                uint32_t v;
                std::memcpy(&v, buf, 4);
                return v;
            }
            case PlyType::kFloat32: {
                float v;
                std::memcpy(&v, buf, 4);
                return v;
            }
            case PlyType::kFloat64: {
                double v;
                std::memcpy(&v, buf, 8);
                return v;
            }
        }
        return 0.0;
    }

    size_t offset() const { return offset_; }
    size_t remaining() const { return bytes_.size() - offset_; }
    Status ExpectEnd() {
        if (enc_ == PlyEncoding::kAscii) {
            while (offset_ < bytes_.size() && std::isspace(bytes_[offset_])) ++offset_;
        }
        if (offset_ != bytes_.size()) {
            return reader_.ErrorAt(offset_, "end of data",
                                   StrCat("expected the file to end, but ", bytes_.size() - offset_, " bytes follow"));
        }
        return Status();
    }
    const BinaryReader& reader() const { return reader_; }

private:
    StatusOr<double> NextToken(std::string_view what) {
        while (offset_ < bytes_.size() && std::isspace(bytes_[offset_])) ++offset_;
        size_t start = offset_;
        while (offset_ < bytes_.size() && !std::isspace(bytes_[offset_])) ++offset_;
        if (start == offset_) { return reader_.ErrorAt(start, what, "expected a number, but the file ends"); }
        std::string token(reinterpret_cast<const char*>(bytes_.data() + start), offset_ - start);
        char* end = nullptr;
        double v = std::strtod(token.c_str(), &end);
        if (end != token.c_str() + token.size()) {
            return reader_.ErrorAt(start, what, StrCat("expected a number, found '", token, "'"));
        }
        return v;
    }

    const std::vector<uint8_t>& bytes_;
    size_t offset_;
    PlyEncoding enc_;
    BinaryReader reader_;
};

const std::vector<double>* Column(const PlyElement& e, std::string_view name) {
    for (size_t i = 0; i < e.properties.size(); ++i) {
        if (e.properties[i].name == name && !e.properties[i].is_list) return &e.columns[i];
    }
    return nullptr;
}

// Walks polylines through an undirected edge graph: starts at degree-1 vertices, in index order.
StatusOr<std::vector<std::vector<uint32_t>>> PolylinesFromEdges(size_t num_vertices, const std::vector<double>& a,
                                                                const std::vector<double>& b,
                                                                const std::string& label) {
    std::vector<std::vector<uint32_t>> adjacency(num_vertices);
    for (size_t i = 0; i < a.size(); ++i) {
        if (a[i] < 0 || b[i] < 0 || a[i] >= double(num_vertices) || b[i] >= double(num_vertices)) {
            return absl::InvalidArgumentError(
                StrCat(label, ": edge ", i, " references a vertex outside 0..", num_vertices - 1));
        }
        auto u = static_cast<uint32_t>(a[i]), v = static_cast<uint32_t>(b[i]);
        adjacency[u].push_back(v);
        adjacency[v].push_back(u);
    }
    std::vector<bool> visited(num_vertices, false);
    std::vector<std::vector<uint32_t>> lines;
    for (uint32_t start = 0; start < num_vertices; ++start) {
        if (visited[start] || adjacency[start].size() != 1) continue;
        std::vector<uint32_t> line{start};
        visited[start] = true;
        uint32_t prev = start, cur = adjacency[start][0];
        while (true) {
            if (visited[cur]) break;
            visited[cur] = true;
            line.push_back(cur);
            if (adjacency[cur].size() != 2) break;  // end of strand (or a branch: stop there)
            uint32_t next = adjacency[cur][0] == prev ? adjacency[cur][1] : adjacency[cur][0];
            prev = cur;
            cur = next;
        }
        lines.push_back(std::move(line));
    }
    return lines;
}

// Where the header ends: just after the line "end_header" (searched in the first MiB).
StatusOr<size_t> FindHeaderEnd(const std::vector<uint8_t>& bytes, const BinaryReader& reader) {
    if (bytes.size() < 4 || std::memcmp(bytes.data(), "ply", 3) != 0 || (bytes[3] != '\n' && bytes[3] != '\r'))
        return reader.ErrorAt(0, "magic", "expected the line \"ply\"");
    static constexpr std::string_view kEnd = "end_header";
    for (size_t pos = 0; pos + kEnd.size() <= bytes.size() && pos < (1u << 20);) {
        size_t eol = pos;
        while (eol < bytes.size() && bytes[eol] != '\n') ++eol;
        std::string_view line(reinterpret_cast<const char*>(bytes.data() + pos), eol - pos);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        if (line == kEnd) return std::min(eol + 1, bytes.size());
        pos = eol + 1;
    }
    return reader.ErrorAt(0, "header", "expected a line \"end_header\"");
}

struct PlyHeader {
    PlyEncoding encoding = PlyEncoding::kAscii;
    std::vector<PlyElement> elements;
};

// One "property" line into the last element.
Status ParsePropertyLine(const std::vector<std::string_view>& tok, std::string_view raw, size_t offset,
                         const BinaryReader& reader, PlyHeader& h) {
    if (h.elements.empty()) return reader.ErrorAt(offset, "property", "appears before any element");
    PlyProperty prop;
    bool ok;
    if (tok.size() == 5 && tok[1] == "list") {
        prop.is_list = true;
        ok = ParseType(tok[2], prop.count_type) && ParseType(tok[3], prop.type);
        prop.name = std::string(tok[4]);
    } else {
        ok = tok.size() == 3 && ParseType(tok[1], prop.type);
        prop.name = tok.size() == 3 ? std::string(tok[2]) : "";
    }
    if (!ok) return reader.ErrorAt(offset, "property", StrCat("cannot parse '", raw, "'"));
    h.elements.back().properties.push_back(prop);
    return Status();
}

// The header's format, elements and properties; errors give the line's byte offset.
StatusOr<PlyHeader> ParseHeader(const std::string& header, const BinaryReader& reader) {
    PlyHeader h;
    bool have_format = false;
    size_t line_offset = 0;
    std::string_view header_view(header);
    for (size_t line_start = 0; line_start < header_view.size();) {
        size_t line_end = header_view.find('\n', line_start);
        if (line_end == std::string_view::npos) line_end = header_view.size();
        std::string_view raw = header_view.substr(line_start, line_end - line_start);
        line_start = line_end + 1;
        const size_t offset = line_offset;
        line_offset += raw.size() + 1;
        std::vector<std::string_view> tok = SplitAny(raw, " \t\r");
        if (tok.empty() || tok[0] == "ply" || tok[0] == "comment" || tok[0] == "obj_info" || tok[0] == "end_header")
            continue;
        if (tok[0] == "format") {
            if (tok.size() < 2) return reader.ErrorAt(offset, "format", "expected an encoding");
            if (tok[1] == "ascii") h.encoding = PlyEncoding::kAscii;
            else if (tok[1] == "binary_little_endian") h.encoding = PlyEncoding::kBinaryLittle;
            else if (tok[1] == "binary_big_endian") h.encoding = PlyEncoding::kBinaryBig;
            else return reader.ErrorAt(offset, "format", StrCat("unknown encoding '", tok[1], "'"));
            have_format = true;
        } else if (tok[0] == "element") {
            uint64_t count = 0;
            if (tok.size() != 3 ||
                std::from_chars(tok[2].data(), tok[2].data() + tok[2].size(), count).ec != std::errc())
                return reader.ErrorAt(offset, "element", "expected 'element NAME COUNT'");
            h.elements.push_back({std::string(tok[1]), count, {}, {}});
        } else if (tok[0] == "property") {
            GROOMLIGHT_RETURN_IF_ERROR(ParsePropertyLine(tok, raw, offset, reader, h));
        } else {
            return reader.ErrorAt(offset, "header", StrCat("unknown keyword '", tok[0], "'"));
        }
    }
    if (!have_format) return reader.ErrorAt(0, "format", "expected a 'format' line");
    return h;
}

// One element's rows into its scalar columns (lists are skipped).
Status ReadElement(PlyElement& e, PlyEncoding encoding, PlyBodyReader& body) {
    // Bound counts by the bytes left (>= 1 byte per row in binary, >= 2 in ASCII) before
    // allocating anything.
    if (e.properties.empty() && e.count > 0)
        return body.reader().ErrorAt(body.offset(), StrCat("element '", e.name, "'"),
                                     StrCat("header says ", e.count, " rows but declares no properties"));
    size_t min_row = 0;
    for (const auto& p : e.properties) min_row += p.is_list ? TypeSize(p.count_type) : TypeSize(p.type);
    if (encoding == PlyEncoding::kAscii) min_row = 2 * std::max<size_t>(e.properties.size(), 1);
    if (min_row > 0 && e.count > body.remaining() / min_row)
        return body.reader().ErrorAt(body.offset(), StrCat("element '", e.name, "'"),
                                     StrCat("header says ", e.count, " rows of at least ", min_row, " bytes, but only ",
                                            body.remaining(), " bytes remain"));
    e.columns.assign(e.properties.size(), {});
    for (size_t p = 0; p < e.properties.size(); ++p)
        if (!e.properties[p].is_list) e.columns[p].reserve(e.count);
    for (uint64_t row = 0; row < e.count; ++row) {
        for (size_t p = 0; p < e.properties.size(); ++p) {
            const PlyProperty& prop = e.properties[p];
            if (prop.is_list) {
                GROOMLIGHT_ASSIGN_OR_RETURN(double n, body.Next(prop.count_type, "list count"));
                if (n < 0 || n > double(body.remaining()))
                    return body.reader().ErrorAt(body.offset(), prop.name, "list count out of range");
                for (int64_t k = 0; k < static_cast<int64_t>(n); ++k) {
                    GROOMLIGHT_ASSIGN_OR_RETURN(double ignored, body.Next(prop.type, prop.name));
                    (void)ignored;
                }
                continue;
            }
            size_t at = body.offset();
            GROOMLIGHT_ASSIGN_OR_RETURN(double v, body.Next(prop.type, StrCat(e.name, ".", prop.name)));
            if (!std::isfinite(v))
                return body.reader().ErrorAt(at, StrCat(e.name, ".", prop.name),
                                             "expected a finite number, found NaN or Inf");
            e.columns[p].push_back(v);
        }
    }
    return Status();
}

// Consecutive runs of nsegs + 1 points, one per strand.
StatusOr<std::vector<std::vector<uint32_t>>> PolylinesFromSegmentCounts(const std::vector<double>& nsegs, size_t nv,
                                                                        const std::string& label) {
    std::vector<std::vector<uint32_t>> lines;
    uint64_t next = 0;
    for (size_t s = 0; s < nsegs.size(); ++s) {
        uint64_t n = static_cast<uint64_t>(nsegs[s]) + 1;
        if (next + n > nv)
            return absl::InvalidArgumentError(
                StrCat(label, ": strand ", s, " needs points up to ", next + n, " but there are ", nv));
        std::vector<uint32_t> line(n);
        for (uint64_t k = 0; k < n; ++k) line[k] = static_cast<uint32_t>(next + k);
        next += n;
        lines.push_back(std::move(line));
    }
    if (next != nv)
        return absl::InvalidArgumentError(StrCat(label, ": strands use ", next, " points but the file has ", nv));
    return lines;
}

// The strands' point indices: a 'strand' element (nsegs), an 'edge' element, or a point cloud
// with a fixed number of points per strand.
StatusOr<std::vector<std::vector<uint32_t>>> Polylines(const std::vector<PlyElement>& elements, size_t nv,
                                                       const BinaryReader& reader, const std::string& label,
                                                       const StrandReadOptions& options) {
    const PlyElement *strand = nullptr, *edge = nullptr;
    for (const auto& e : elements) {
        if (e.name == "strand" || e.name == "strands") strand = &e;
        if (e.name == "edge") edge = &e;
    }
    if (strand) {
        const auto* nsegs = Column(*strand, "nsegs");
        if (!nsegs) return reader.ErrorAt(0, "strand", "expected a property 'nsegs'");
        return PolylinesFromSegmentCounts(*nsegs, nv, label);
    }
    if (edge) {
        const auto *v1 = Column(*edge, "vertex1"), *v2 = Column(*edge, "vertex2");
        if (!v1 || !v2) return reader.ErrorAt(0, "edge", "expected properties vertex1 and vertex2");
        return PolylinesFromEdges(nv, *v1, *v2, label);
    }
    if (options.ply_points_per_strand < 2)
        return absl::InvalidArgumentError(
            StrCat(label, ": no 'strand' or 'edge' element; give the points per strand for a point cloud"));
    const uint32_t L = options.ply_points_per_strand;
    if (nv % L != 0)
        return absl::InvalidArgumentError(
            StrCat(label, ": ", nv, " points are not a multiple of ", L, " points per strand"));
    std::vector<std::vector<uint32_t>> lines;
    for (size_t s = 0; s < nv / L; ++s) {
        std::vector<uint32_t> line(L);
        for (uint32_t k = 0; k < L; ++k) line[k] = static_cast<uint32_t>(s * L + k);
        lines.push_back(std::move(line));
    }
    return lines;
}

}  // namespace

StatusOr<StrandSet> ParsePlyStrands(const std::vector<uint8_t>& bytes, const std::string& label,
                                    const StrandReadOptions& options) {
    BinaryReader header_reader(bytes, label);
    GROOMLIGHT_ASSIGN_OR_RETURN(size_t header_end, FindHeaderEnd(bytes, header_reader));
    const std::string header(reinterpret_cast<const char*>(bytes.data()), header_end);
    GROOMLIGHT_ASSIGN_OR_RETURN(PlyHeader h, ParseHeader(header, header_reader));
    PlyBodyReader body(bytes, header_end, h.encoding, label);
    for (PlyElement& e : h.elements) GROOMLIGHT_RETURN_IF_ERROR(ReadElement(e, h.encoding, body));
    GROOMLIGHT_RETURN_IF_ERROR(body.ExpectEnd());

    const PlyElement* vertex = nullptr;
    for (const auto& e : h.elements)
        if (e.name == "vertex") vertex = &e;
    if (!vertex) return header_reader.ErrorAt(0, "header", "expected an 'element vertex'");
    const auto *x = Column(*vertex, "x"), *y = Column(*vertex, "y"), *z = Column(*vertex, "z");
    if (!x || !y || !z) return header_reader.ErrorAt(0, "vertex", "expected properties x, y and z");
    const auto* thickness = Column(*vertex, "thickness");
    const auto *red = Column(*vertex, "red"), *green = Column(*vertex, "green"), *blue = Column(*vertex, "blue");
    GROOMLIGHT_ASSIGN_OR_RETURN(auto lines, Polylines(h.elements, vertex->count, header_reader, label, options));

    StrandSet set;
    for (const auto& line : lines) {
        for (uint32_t i : line) {
            set.points.emplace_back(float((*x)[i]), float((*y)[i]), float((*z)[i]));
            if (thickness) set.radius.push_back(0.5f * float((*thickness)[i]));
            if (red && green && blue)
                set.color.emplace_back(float((*red)[i] / 255.0), float((*green)[i] / 255.0), float((*blue)[i] / 255.0));
        }
        set.offsets.push_back(static_cast<uint32_t>(set.points.size()));
    }
    GROOMLIGHT_RETURN_IF_ERROR(set.Validate(label));
    return set;
}

std::vector<uint8_t> EncodePlyStrands(const StrandSet& set, bool ascii) {
    std::ostringstream h;
    h << "ply\nformat " << (ascii ? "ascii" : "binary_little_endian") << " 1.0\n"
      << "comment written by groomlight\n"
      << "element vertex " << set.num_points() << "\nproperty float x\nproperty float y\nproperty float z\n";
    if (!set.radius.empty()) h << "property float thickness\n";
    h << "element strand " << set.num_strands() << "\nproperty ushort nsegs\nend_header\n";
    std::string head = h.str();
    std::vector<uint8_t> out(head.begin(), head.end());
    auto put = [&out](const auto& v) { AppendBytes(out, v); };
    for (size_t i = 0; i < set.num_points(); ++i) {
        const Vec3f& p = set.points[i];
        if (ascii) {
            // Shortest round-trip text, so ASCII files reproduce the floats exactly.
            std::string line;
            auto add = [&line](float v) {
                char buf[32];
                auto res = std::to_chars(buf, buf + sizeof(buf), v);
                if (!line.empty()) line += ' ';
                line.append(buf, res.ptr);
            };
            add(p.x);
            add(p.y);
            add(p.z);
            if (!set.radius.empty()) add(2.f * set.radius[i]);
            line += "\n";
            out.insert(out.end(), line.begin(), line.end());
        } else {
            put(p.x);
            put(p.y);
            put(p.z);
            if (!set.radius.empty()) put(2.f * set.radius[i]);
        }
    }
    for (size_t s = 0; s < set.num_strands(); ++s) {
        auto nsegs = static_cast<uint16_t>(set.strand_size(s) - 1);
        if (ascii) {
            std::string line = StrCat(nsegs, "\n");
            out.insert(out.end(), line.begin(), line.end());
        } else {
            put(nsegs);
        }
    }
    return out;
}

}  // namespace groomlight::geometry
