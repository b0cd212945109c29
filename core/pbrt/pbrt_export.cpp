#include "core/pbrt/pbrt_export.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "core/base/binary_reader.h"
#include "core/base/strings.h"

namespace groomlight::pbrt {

namespace {

Vec3d Log(const Vec3d& v) {
    return {std::log(std::max(v.x, 1e-6)), std::log(std::max(v.y, 1e-6)), std::log(std::max(v.z, 1e-6))};
}
Vec3d Exp(const Vec3d& v) { return {std::exp(v.x), std::exp(v.y), std::exp(v.z)}; }

// Numbers as pbrt reads them: enough digits to round-trip a float.
void Num(std::string& out, double v) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.9g", v);
    out += buf;
}
void Nums(std::string& out, std::initializer_list<double> vs) {
    bool first = true;
    for (double v : vs) {
        if (!first) out += ' ';
        first = false;
        Num(out, v);
    }
}

}  // namespace

std::vector<Vec3d> StrandAbsorption(const geometry::StrandSet& strands, const render::HairMaterial& m) {
    std::vector<Vec3d> out(strands.num_strands(), Vec3d(m.sigma_a));
    if (m.point_sigma_a.size() != strands.num_points()) return out;
    for (size_t s = 0; s < strands.num_strands(); ++s) {
        Vec3d sum;
        for (uint32_t p = strands.offsets[s]; p < strands.offsets[s + 1]; ++p) sum += Log(Vec3d(m.point_sigma_a[p]));
        out[s] = Exp(sum / double(std::max<uint32_t>(1, strands.strand_size(s))));
    }
    return out;
}

AbsorptionGroups GroupAbsorption(const std::vector<Vec3d>& strand_sigma_a, int max_groups) {
    AbsorptionGroups g;
    const size_t n = strand_sigma_a.size();
    g.group_of_strand.assign(n, 0);
    if (n == 0) return g;
    std::vector<Vec3d> logs(n);
    for (size_t i = 0; i < n; ++i) logs[i] = Log(strand_sigma_a[i]);
    std::vector<size_t> order(n);
    std::iota(order.begin(), order.end(), size_t(0));
    auto key = [&](size_t i) { return logs[i].x + logs[i].y + logs[i].z; };
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return key(a) < key(b); });
    const size_t k = std::min<size_t>(size_t(std::max(1, max_groups)), n);
    std::vector<Vec3d> centres(k);
    for (size_t c = 0; c < k; ++c) centres[c] = logs[order[(2 * c + 1) * n / (2 * k)]];  // quantile midpoints
    for (int iteration = 0; iteration < 50; ++iteration) {
        bool moved = false;
        for (size_t i = 0; i < n; ++i) {
            uint32_t best = 0;
            double best_d = 1e300;
            for (size_t c = 0; c < k; ++c) {
                double d = LengthSquared(logs[i] - centres[c]);
                if (d < best_d) {
                    best_d = d;
                    best = uint32_t(c);
                }
            }
            moved |= best != g.group_of_strand[i] || iteration == 0;
            g.group_of_strand[i] = best;
        }
        std::vector<Vec3d> sum(k);
        std::vector<size_t> count(k, 0);
        for (size_t i = 0; i < n; ++i) {
            sum[g.group_of_strand[i]] += logs[i];
            ++count[g.group_of_strand[i]];
        }
        for (size_t c = 0; c < k; ++c)
            if (count[c]) centres[c] = sum[c] / double(count[c]);
        if (!moved) break;
    }
    // Drop empty groups, renumbering in order.
    std::vector<size_t> count(k, 0);
    for (uint32_t c : g.group_of_strand) ++count[c];
    std::vector<uint32_t> renumber(k, 0);
    for (size_t c = 0; c < k; ++c) {
        if (!count[c]) continue;
        renumber[c] = uint32_t(g.sigma_a.size());
        g.sigma_a.push_back(Exp(centres[c]));
    }
    for (uint32_t& c : g.group_of_strand) c = renumber[c];
    return g;
}

namespace {

// The camera (pbrt's camera space is OpenCV's with y up), film, sampler and integrator.
void WriteCameraAndFilm(std::string& out, const PbrtSceneInput& in) {
    if (!in.camera) {
        out += StrCat("Film \"rgb\" \"string filename\" [ \"", in.image, "\" ]\n");
        return;
    }
    // M = diag(1, -1, 1, 1) [R t], column-major.
    const capture::Camera& c = *in.camera;
    double M[4][4] = {};
    for (int i = 0; i < 3; ++i) {
        double sign = i == 1 ? -1 : 1;
        for (int j = 0; j < 3; ++j) M[i][j] = sign * c.R[size_t(i)][size_t(j)];
        M[i][3] = sign * c.t[size_t(i)];
    }
    M[3][3] = 1;
    out += "Transform [ ";
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) {
            Num(out, M[i][j]);
            out += ' ';
        }
    out += "]\n";
    // General intrinsics: fov 90 (tan = 1 on the shorter axis) and the screen window.
    out += "Camera \"perspective\" \"float fov\" [ 90 ] \"float screenwindow\" [ ";
    Nums(out,
         {-(c.cx + 0.5) / c.fx, (c.width - c.cx - 0.5) / c.fx, (c.cy + 0.5 - c.height) / c.fy, (c.cy + 0.5) / c.fy});
    out += " ]\n";
    out += StrCat("Film \"rgb\" \"integer xresolution\" [ ", c.width, " ] \"integer yresolution\" [ ", c.height,
                  " ] \"string filename\" [ \"", in.image, "\" ]\n");
}

void WriteLightsAndMaterials(std::string& out, const PbrtSceneInput& in, const AbsorptionGroups& groups) {
    const render::HairMaterial& m = *in.material;
    for (const capture::PointLight& l : in.lights) {
        out += "LightSource \"point\" \"point3 from\" [ ";
        Nums(out, {l.position.x, l.position.y, l.position.z});
        out += " ] \"rgb I\" [ ";
        Nums(out, {l.intensity.x, l.intensity.y, l.intensity.z});
        out += " ]\n";
    }
    for (size_t g = 0; g < groups.sigma_a.size(); ++g) {
        const Vec3d& sa = groups.sigma_a[g];
        out += StrCat("MakeNamedMaterial \"hair_", g, "\" \"string type\" [ \"hair\" ] \"rgb sigma_a\" [ ");
        Nums(out, {sa.x, sa.y, sa.z});
        out += " ] \"float beta_m\" [ ";
        Num(out, m.beta_m);
        out += " ] \"float beta_n\" [ ";
        Num(out, m.beta_n);
        out += " ] \"float alpha\" [ ";
        Num(out, m.alpha_degrees);
        out += " ] \"float eta\" [ ";
        Num(out, m.eta);
        out += " ]\n";
    }
}

// The head: a diffuse mesh, its reflectance uniform or an image over its UVs (bilinear,
// repeating, as the renderer looks it up).
void WriteHead(std::string& out, const PbrtSceneInput& in) {
    if (!in.head || in.head->triangles.empty()) return;
    const bool textured = !in.head_albedo_texture.empty() && in.head->has_uvs();
    out += "AttributeBegin\n";
    if (textured) {
        out += StrCat("Texture \"head_albedo\" \"spectrum\" \"imagemap\" \"string filename\" [ \"",
                      in.head_albedo_texture, "\" ] \"string encoding\" [ \"linear\" ]\n",
                      "Material \"diffuse\" \"texture reflectance\" [ \"head_albedo\" ]\n");
    } else {
        out += "Material \"diffuse\" \"rgb reflectance\" [ ";
        Nums(out, {in.head_albedo.x, in.head_albedo.y, in.head_albedo.z});
        out += " ]\n";
    }
    out += "Shape \"trianglemesh\" \"point3 P\" [ ";
    for (const Vec3f& p : in.head->positions) {
        Nums(out, {p.x, p.y, p.z});
        out += ' ';
    }
    if (textured) {
        out += "] \"point2 uv\" [ ";
        for (const Vec2f& t : in.head->uvs) {
            Nums(out, {t.x, t.y});
            out += ' ';
        }
    }
    out += "] \"integer indices\" [ ";
    for (const auto& t : in.head->triangles) out += StrCat(t[0], " ", t[1], " ", t[2], " ");
    out += "]\nAttributeEnd\n";
}

// The cubic Bezier control points of a strand's curve in `basis`, as one C0 chain (segment k's
// last point is segment k+1's first): straight segments at thirds, and the uniform B-spline and
// Catmull-Rom segments over phantom end points 2 p0 - p1 and 2 pn - pn-1 (exact conversions).
std::vector<Vec3d> BezierChain(const geometry::StrandSet& strands, size_t s, render::CurveBasis basis) {
    const uint32_t b = strands.offsets[s], n = strands.strand_size(s);
    auto point = [&](int64_t k) {
        if (k < 0) return Vec3d(strands.points[b]) * 2.0 - Vec3d(strands.points[b + 1]);
        if (k >= int64_t(n)) return Vec3d(strands.points[b + n - 1]) * 2.0 - Vec3d(strands.points[b + n - 2]);
        return Vec3d(strands.points[b + uint32_t(k)]);
    };
    std::vector<Vec3d> out;
    for (int64_t k = 0; k + 1 < int64_t(n); ++k) {
        const Vec3d p0 = point(k - 1), p1 = point(k), p2 = point(k + 1), p3 = point(k + 2);
        Vec3d c[4];
        if (basis == render::CurveBasis::kLinear)
            c[0] = p1, c[1] = p1 + (p2 - p1) / 3.0, c[2] = p1 + (p2 - p1) * (2.0 / 3), c[3] = p2;
        else if (basis == render::CurveBasis::kCatmullRom)
            c[0] = p1, c[1] = p1 + (p2 - p0) / 6.0, c[2] = p2 - (p3 - p1) / 6.0, c[3] = p2;
        else
            c[0] = (p0 + p1 * 4.0 + p2) / 6.0, c[1] = (p1 * 2.0 + p2) / 3.0, c[2] = (p1 + p2 * 2.0) / 3.0,
            c[3] = (p1 + p2 * 4.0 + p3) / 6.0;
        if (k == 0) out.push_back(c[0]);
        out.insert(out.end(), {c[1], c[2], c[3]});
    }
    return out;
}

// One curve per strand, grouped by material, in the scene's basis converted to Bezier.
void WriteStrands(std::string& out, const PbrtSceneInput& in, const AbsorptionGroups& groups,
                  PbrtExportReport& report) {
    const geometry::StrandSet& strands = *in.strands;
    const double width = 2 * in.radius;
    for (size_t g = 0; g < groups.sigma_a.size(); ++g) {
        out += StrCat("AttributeBegin\nNamedMaterial \"hair_", g, "\"\n");
        for (size_t s = 0; s < strands.num_strands(); ++s) {
            if (groups.group_of_strand[s] != g || strands.strand_size(s) < 2) continue;
            out +=
                "Shape \"curve\" \"string type\" [ \"cylinder\" ] \"string basis\" [ \"bezier\" ] \"integer degree\" [ "
                "3 ] \"float width\" [ ";
            Num(out, width);
            out += " ] \"point3 P\" [ ";
            for (const Vec3d& q : BezierChain(strands, s, in.basis)) {
                Nums(out, {q.x, q.y, q.z});
                out += ' ';
                ++report.control_points;
            }
            out += "]\n";
            ++report.strands;
        }
        out += "AttributeEnd\n";
    }
}

}  // namespace

StatusOr<PbrtExportReport> WritePbrtScene(const std::filesystem::path& file, const PbrtSceneInput& in,
                                          int max_materials) {
    if (!in.strands || !in.material) return absl::InvalidArgumentError("pbrt export: no strands or no material");
    if (max_materials < 1) return absl::InvalidArgumentError("pbrt export: --materials must be >= 1");
    const geometry::StrandSet& strands = *in.strands;
    for (const Vec3f& p : strands.points)
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
            return absl::InvalidArgumentError("pbrt export: the strands have a non-finite point");
    PbrtExportReport report;
    const std::vector<Vec3d> strand_sa = StrandAbsorption(strands, *in.material);
    const AbsorptionGroups groups = GroupAbsorption(strand_sa, max_materials);
    for (size_t s = 0; s < strand_sa.size(); ++s)
        for (int c = 0; c < 3; ++c) {
            double want = strand_sa[s][size_t(c)], got = groups.sigma_a[groups.group_of_strand[s]][size_t(c)];
            report.max_sigma_a_error = std::max(report.max_sigma_a_error, std::abs(got - want) / std::max(want, 1e-9));
        }
    report.materials = int(groups.sigma_a.size());

    std::string out;
    out.reserve(strands.num_points() * 3 * 3 * 12 + 4096);
    out += "# pbrt-v4 scene written by GroomLight: the fitted stage-1 hair (Chiang BSDF) on the capture's strands.\n";
    out += StrCat("# ", strands.num_strands(), " strands as cubic Bezier cylinders; per-strand absorption in ",
                  report.materials,
                  " materials (largest relative difference from a strand's own: ", report.max_sigma_a_error, ").\n");
    out += "# Not exported: rotation correctives and the stage-2 residual (no pbrt counterpart).\n";
    WriteCameraAndFilm(out, in);
    out += StrCat("Sampler \"zsobol\" \"integer pixelsamples\" [ ", in.spp, " ]\n");
    out += StrCat("Integrator \"volpath\" \"integer maxdepth\" [ ", in.max_depth, " ]\n");
    out += "WorldBegin\n";
    WriteLightsAndMaterials(out, in, groups);
    WriteHead(out, in);
    WriteStrands(out, in, groups, report);
    GROOMLIGHT_RETURN_IF_ERROR(WriteFileBytesAtomically(file, out.data(), out.size()));
    return report;
}

}  // namespace groomlight::pbrt
