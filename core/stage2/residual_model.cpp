#include "core/stage2/residual_model.h"

#include <algorithm>
#include <cmath>

#include "core/base/binary_reader.h"
#include "core/base/strings.h"

namespace groomlight::stage2 {

namespace {
constexpr char kResidualMagic[8] = {'G', 'L', 'R', 'E', 'S', 'I', 'D', '1'};
}  // namespace

std::string ResidualConfig::ToString() const {
    return StrCat("l_v ", view_degree, ", l_l ", light_degree, ", k ", anchors, ", strands ", strand_fraction);
}

double FibreIrradiance(const splat::Gaussian3D& g, const Vec3d& light_position, Vec3d& to_light) {
    Vec3d d = light_position - Vec3d(g.mean);
    double d2 = LengthSquared(d);
    if (!(d2 > 0)) {
        to_light = Vec3d(0, 0, 1);
        return 0;
    }
    to_light = d / std::sqrt(d2);
    double along = Dot(to_light, Vec3d(g.axis));
    return std::sqrt(std::max(0.0, 1 - along * along)) / d2;
}

std::array<Vec3d, splat::kMaxShCount> FibreEnvironmentSh(const std::vector<splat::ShCell>& cells, const Vec3f& axis) {
    std::array<Vec3d, splat::kMaxShCount> e{};
    const Vec3d t(axis);
    for (const splat::ShCell& c : cells) {
        double along = Dot(c.direction, t);
        double cos_i = std::sqrt(std::max(0.0, 1 - along * along));
        for (int k = 0; k < splat::kMaxShCount; ++k) e[size_t(k)] += c.e[size_t(k)] * cos_i;
    }
    return e;
}

AnchorPair AnchorsAt(int anchors, float s) {
    AnchorPair p;
    if (anchors <= 1) return p;
    float pos = std::clamp(s, 0.f, 1.f) * float(anchors - 1);
    uint32_t a0 = std::min(uint32_t(pos), uint32_t(anchors - 2));
    p.a0 = a0;
    p.a1 = a0 + 1;
    p.w1 = pos - float(a0);
    p.w0 = 1 - p.w1;
    return p;
}

Vec3d ResidualModel::Contract(const splat::Gaussian3D& g, const Vec3d& eye, const double* light_sh[3]) const {
    const int nv = config_.nv(), nl = config_.nl();
    double yv[splat::kMaxShCount];
    splat::EvalSh(config_.view_degree, Normalize(Vec3d(g.mean) - eye), yv);
    AnchorPair ap = AnchorsAt(config_.anchors, g.s);
    Vec3d out;
    for (int c = 0; c < 3; ++c) {
        double sum = 0;
        for (int side = 0; side < 2; ++side) {
            float w = side == 0 ? ap.w0 : ap.w1;
            if (w == 0) continue;
            const double* C = &coeffs_[Offset(g.strand, side == 0 ? ap.a0 : ap.a1, c)];
            for (int jv = 0; jv < nv; ++jv) {
                double row = 0;
                for (int jl = 0; jl < nl; ++jl) row += C[jv * nl + jl] * light_sh[c][jl];
                sum += w * yv[jv] * row;
            }
        }
        out[size_t(c)] = sum;
    }
    return out;
}

Vec3d ResidualModel::PointLightColor(const splat::Gaussian3D& g, const Vec3d& eye,
                                     const capture::PointLight& light) const {
    Vec3d w;
    double irradiance = FibreIrradiance(g, light.position, w);
    double yl[splat::kMaxShCount];
    splat::EvalSh(config_.light_degree, w, yl);
    const double* sh[3] = {yl, yl, yl};
    Vec3d c = Contract(g, eye, sh);
    return Mul(c, light.intensity) * irradiance;
}

Vec3d ResidualModel::EnvironmentColor(const splat::Gaussian3D& g, const Vec3d& eye,
                                      const std::array<Vec3d, splat::kMaxShCount>& env) const {
    double e[3][splat::kMaxShCount];
    for (int k = 0; k < splat::kMaxShCount; ++k)
        for (int c = 0; c < 3; ++c) e[c][k] = env[size_t(k)][size_t(c)];
    const double* sh[3] = {e[0], e[1], e[2]};
    return Contract(g, eye, sh);
}

Status WriteResidual(const std::filesystem::path& path, const ResidualModel& model) {
    std::vector<uint8_t> bytes(kResidualMagic, kResidualMagic + 8);
    const ResidualConfig& c = model.config();
    AppendBytes(bytes, uint32_t(1));
    AppendBytes(bytes, int32_t(c.view_degree));
    AppendBytes(bytes, int32_t(c.light_degree));
    AppendBytes(bytes, int32_t(c.anchors));
    AppendBytes(bytes, int32_t(c.segments));
    AppendBytes(bytes, c.strand_fraction);
    AppendBytes(bytes, c.seed);
    AppendBytes(bytes, uint64_t(model.num_strands()));
    for (double v : model.coeffs()) AppendBytes(bytes, float(v));
    return WriteFileBytesAtomically(path, bytes.data(), bytes.size());
}

StatusOr<ResidualModel> ReadResidual(const std::filesystem::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    BinaryReader r(bytes, path.string());
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectMagic(std::string_view(kResidualMagic, 8), "a stage-2 residual file"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint32_t version, r.Read<uint32_t>("version"));
    if (version != 1) return r.Error("version", "version 1");
    ResidualConfig c;
    GROOMLIGHT_ASSIGN_OR_RETURN(c.view_degree, r.Read<int32_t>("view degree"));
    GROOMLIGHT_ASSIGN_OR_RETURN(c.light_degree, r.Read<int32_t>("light degree"));
    GROOMLIGHT_ASSIGN_OR_RETURN(c.anchors, r.Read<int32_t>("anchors"));
    GROOMLIGHT_ASSIGN_OR_RETURN(c.segments, r.Read<int32_t>("segments"));
    GROOMLIGHT_ASSIGN_OR_RETURN(c.strand_fraction, r.Read<double>("strand fraction"));
    GROOMLIGHT_ASSIGN_OR_RETURN(c.seed, r.Read<uint64_t>("seed"));
    if (c.view_degree < 0 || c.view_degree > 3 || c.light_degree < 0 || c.light_degree > 3)
        return r.Error("degrees", "view and light degrees in 0..3");
    if (c.anchors < 1 || c.anchors > 64 || c.segments < 1) return r.Error("anchors", "1..64 anchors, >= 1 segment");
    if (!(c.strand_fraction > 0 && c.strand_fraction <= 1)) return r.Error("strand fraction", "a value in (0, 1]");
    GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t strands, r.Read<uint64_t>("strand count"));
    if (strands > r.remaining()) return r.Error("strand count", "a count that fits the file");
    ResidualModel model(c, strands);
    std::vector<float> values;
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(model.coeffs().size(), "coefficients", values));
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
    for (size_t i = 0; i < values.size(); ++i) {
        if (!std::isfinite(values[i]))
            return r.ErrorAt(0, "coefficients", StrCat("finite values (entry ", i, " is not)"));
        model.coeffs()[i] = values[i];
    }
    return model;
}

}  // namespace groomlight::stage2
