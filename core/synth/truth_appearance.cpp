#include "core/synth/truth_appearance.h"

#include <cmath>
#include <cstring>
#include <limits>

#include "core/base/binary_reader.h"
#include "core/base/rng.h"
#include "core/base/strings.h"
#include "core/bsdf/chiang_hair.h"

namespace groomlight::synth {
namespace {

constexpr char kMagic[8] = {'G', 'L', 'T', 'R', 'U', 'T', 'H', '1'};

// Wisps: `count` random strands' roots as centres, every strand joins the nearest centre.
std::vector<uint32_t> AssignWisps(const geometry::StrandSet& strands, size_t count, Pcg32& rng) {
    size_t ns = strands.num_strands();
    std::vector<Vec3f> centres;
    for (size_t k = 0; k < count; ++k) centres.push_back(strands.root(rng.NextBounded(uint32_t(ns))));
    std::vector<uint32_t> wisp(ns, 0);
    for (size_t s = 0; s < ns; ++s) {
        float best = std::numeric_limits<float>::infinity();
        for (size_t k = 0; k < centres.size(); ++k) {
            float d = LengthSquared(strands.root(s) - centres[k]);
            if (d < best) {
                best = d;
                wisp[s] = uint32_t(k);
            }
        }
    }
    return wisp;
}

}  // namespace

render::HairMaterial TruthAppearance::RenderMaterial() const {
    render::HairMaterial m = material;
    m.hook = &effects;
    return m;
}

void SetTruthGlobals(const AppearanceConfig& c, TruthAppearance& truth) {
    render::HairMaterial& m = truth.material;
    m.beta_m = float(c.beta_m);
    m.beta_n = float(c.beta_n);
    m.alpha_degrees = float(c.alpha_degrees);
    m.eta = float(c.eta);
    truth.effects.glint_width_degrees = float(c.glint_width_degrees);
    truth.effects.haze_strength = float(c.haze_strength);
    truth.effects.haze_width_degrees = float(c.haze_width_degrees);
    m.sigma_a = Vec3f(bsdf::SigmaAFromConcentration(c.eumelanin, c.pheomelanin));
}

TruthAppearance BuildTruthAppearance(const geometry::StrandSet& strands, const AppearanceConfig& c, uint64_t seed) {
    TruthAppearance t;
    render::HairMaterial& m = t.material;
    TruthEffects& e = t.effects;
    SetTruthGlobals(c, t);

    size_t ns = strands.num_strands();
    Pcg32 rng(HashCombine(seed, 0x7275746875ULL));  // one stream: the whole truth from the seed
    size_t wisps = std::max<size_t>(1, size_t(std::lround(double(ns) / c.wisp_strands)));
    t.strand_wisp = AssignWisps(strands, wisps, rng);
    std::vector<double> wisp_factor(wisps);
    for (double& f : wisp_factor) f = std::exp(c.wisp_sigma * rng.NextGaussian());

    t.strand_odd.assign(ns, 0);
    e.strand_roughness_scale.assign(ns, 1.f);
    e.strand_glint.assign(ns, 0.f);
    for (size_t s = 0; s < ns; ++s) {
        t.strand_odd[s] = rng.NextDouble() < c.odd_fraction;
        e.strand_roughness_scale[s] = float(std::exp(c.roughness_sigma * rng.NextGaussian()));
        if (rng.NextDouble() < c.glint_fraction) e.strand_glint[s] = float(c.glint_strength * (0.5 + rng.NextDouble()));
    }
    std::vector<float> w = geometry::NormalizedArcLength(strands);
    m.point_sigma_a.resize(strands.num_points());
    for (size_t s = 0; s < ns; ++s) {
        double eu = t.strand_odd[s] ? c.odd_eumelanin : c.eumelanin * wisp_factor[t.strand_wisp[s]];
        double pheo = t.strand_odd[s] ? c.odd_pheomelanin : c.pheomelanin * wisp_factor[t.strand_wisp[s]];
        for (uint32_t p = strands.offsets[s]; p < strands.offsets[s + 1]; ++p) {
            double along = 1.0 - c.tip_lightening * w[p];
            m.point_sigma_a[p] = Vec3f(bsdf::SigmaAFromConcentration(eu * along, pheo * along));
        }
    }
    return t;
}

Status WriteTruthAppearance(const std::filesystem::path& path, const TruthAppearance& truth) {
    const render::HairMaterial& m = truth.material;
    const TruthEffects& e = truth.effects;
    size_t ns = truth.strand_wisp.size(), np = m.point_sigma_a.size();
    if (e.strand_glint.size() != ns || e.strand_roughness_scale.size() != ns || truth.strand_odd.size() != ns)
        return absl::InvalidArgumentError("truth appearance: per-strand arrays differ in length");
    std::vector<uint8_t> bytes(kMagic, kMagic + 8);
    auto put_all = [&](const auto& values) {
        for (const auto& v : values) AppendBytes(bytes, v);
    };
    AppendBytes(bytes, uint64_t(np));
    AppendBytes(bytes, uint64_t(ns));
    put_all(m.point_sigma_a);
    put_all(e.strand_roughness_scale);
    put_all(e.strand_glint);
    put_all(truth.strand_wisp);
    put_all(truth.strand_odd);
    return WriteFileBytesAtomically(path, bytes.data(), bytes.size());
}

StatusOr<TruthAppearance> ReadTruthAppearance(const std::filesystem::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    BinaryReader r(bytes, path.string());
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectMagic(std::string_view(kMagic, 8), "a truth appearance file"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t np, r.Read<uint64_t>("point count"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t ns, r.Read<uint64_t>("strand count"));
    TruthAppearance t;
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(np, "point sigma_a", t.material.point_sigma_a));
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(ns, "strand roughness", t.effects.strand_roughness_scale));
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(ns, "strand glint", t.effects.strand_glint));
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(ns, "strand wisp", t.strand_wisp));
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(ns, "strand odd flag", t.strand_odd));
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
    return t;
}

}  // namespace groomlight::synth
