// Stage-1 parameters (GroomLight section 3.2): global Chiang parameters, the scalp-aligned
// absorption volume sigma_a(u, v, w), the rotation-corrective volume r(u, v, w), a gain per
// light and the head's Lambertian albedo (fitted when the capture does not state it). The optimiser works on unconstrained values; smooth maps keep every physical value in
// its range (sigmoids for beta and eta, tanh for alpha and rotations, exp for sigma_a and gains).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/render/path_tracer.h"

namespace groomlight::stage1 {

struct VolumeSize {
    int layers = 4, height = 8, width = 8;  ///< along w (root to tip), v, u
    size_t texels() const { return size_t(layers) * size_t(height) * size_t(width); }
};

/// Which groups move; the paper's ablations: orig = homogeneous sigma_a, no correctives;
/// nocorr = volume, no correctives; full = everything.
struct ParamGroups {
    bool globals = true, sigma_volume = true, rotations = true, gains = true;
};

enum class Group { kGlobal, kSigma, kRotation, kGain, kHead };
const char* GroupName(Group g);

/// How an unconstrained raw value maps into its physical range.
enum class Reparam {
    kSigmoid,  ///< lo + (hi - lo) / (1 + exp(-x))
    kTanh,  ///< hi tanh(x / hi), |value| < hi
    kExp,  ///< exp(x), positive
};

/// The stage-1 parameters, in the order of the raw vector.
enum class ParamId { kBetaM, kBetaN, kAlpha, kEta, kSigmaA, kRotation, kGain, kHeadAlbedo };

/// One entry of the parameter registry: what the optimiser, the gradient engine and the
/// checkpoints need to know of a parameter.
struct ParamInfo {
    const char* name;
    Group group;
    Reparam reparam;
    double lo, hi;  ///< the physical range (kTanh: -hi..hi, hi from the fit for rotations; kExp: unused)
    int slot;  ///< first derivative slot at a path vertex (bsdf::Dual), -1: not a BSDF input
    int width;  ///< values per entry: 1, or 3 (RGB, xyz)
};
const ParamInfo& InfoOf(ParamId id);
/// The derivative slots of a vertex: sigma_a RGB, rotation xyz, beta_m, beta_n, alpha, eta.
inline constexpr int kVertexSlots = 10;

/// The maps of the registry, for a bound `hi` (kTanh) or the entry's own range.
double ToPhysical(const ParamInfo& info, double raw, double hi);
double ToRaw(const ParamInfo& info, double physical, double hi);
double Jacobian(const ParamInfo& info, double raw, double hi);  ///< d physical / d raw

/// Trilinear stencil into a volume: bilinear in (u, v), linear in w, clamped at the borders.
struct Stencil {
    std::array<uint32_t, 8> texel{};
    std::array<float, 8> weight{};
};
Stencil VolumeStencil(const VolumeSize& size, const Vec3f& uvw);
/// Point p's stencil: `cached[p]` when `cached` covers every point of `uvw`, else computed.
inline Stencil PointStencil(const std::vector<Stencil>& cached, const VolumeSize& size, const std::vector<Vec3f>& uvw,
                            size_t p) {
    return cached.size() == uvw.size() ? cached[p] : VolumeStencil(size, uvw[p]);
}
/// A volume's value at a stencil, from its texels' values (SigmaTexelValues, RotationTexelValues).
inline Vec3d InterpolateTexels(const Stencil& s, const std::vector<Vec3d>& texels) {
    Vec3d out;
    for (size_t k = 0; k < 8; ++k) out += texels[s.texel[k]] * double(s.weight[k]);
    return out;
}

class Stage1Params {
public:
    static constexpr int kGlobals = 4;  // beta_m, beta_n, alpha, eta: ParamId 0..3, raw 0..3
    Stage1Params() = default;
    Stage1Params(VolumeSize sigma, VolumeSize rotation, size_t lights, double max_rotation_degrees);

    /// Start: the given globals, a homogeneous sigma_a, no rotation, unit gains (the head's
    /// albedo is kept).
    void Initialise(double beta_m, double beta_n, double alpha_degrees, double eta, const Vec3d& sigma_a);
    /// The four globals alone (each inside its open range: kBetaMin..kBetaMax, |alpha| < kAlphaMax,
    /// kEtaMin..kEtaMax), volumes and gains kept.
    void SetGlobals(double beta_m, double beta_n, double alpha_degrees, double eta);

    const VolumeSize& sigma_size() const { return sigma_size_; }
    const VolumeSize& rotation_size() const { return rotation_size_; }
    size_t num_lights() const { return lights_; }
    size_t size() const { return raw_.size(); }
    std::vector<double>& raw() { return raw_; }
    const std::vector<double>& raw() const { return raw_; }
    Group GroupOf(size_t index) const;
    size_t sigma_offset() const { return kGlobals; }
    size_t rotation_offset() const { return kGlobals + 3 * sigma_size_.texels(); }
    size_t gain_offset() const { return rotation_offset() + 3 * rotation_size_.texels(); }
    size_t head_offset() const { return gain_offset() + 3 * lights_; }

    // Physical values and their derivative with respect to the raw value.
    /// Global i (ParamId 0..3) as its physical value.
    double Global(int i) const { return ToPhysical(InfoOf(ParamId(i)), raw_[size_t(i)], 0); }
    double beta_m() const { return Global(0); }
    double beta_n() const { return Global(1); }
    double alpha_degrees() const { return Global(2); }
    double eta() const { return Global(3); }
    /// d(physical)/d(raw) of global i.
    double GlobalJacobian(int i) const { return Jacobian(InfoOf(ParamId(i)), raw_[size_t(i)], 0); }
    double SigmaTexel(size_t texel, int c) const { return std::exp(raw_[sigma_offset() + 3 * texel + size_t(c)]); }
    double RotationTexel(size_t texel, int c) const {
        return ToPhysical(InfoOf(ParamId::kRotation), raw_[rotation_offset() + 3 * texel + size_t(c)], max_rotation_);
    }
    double RotationJacobian(size_t texel, int c) const {
        return Jacobian(InfoOf(ParamId::kRotation), raw_[rotation_offset() + 3 * texel + size_t(c)], max_rotation_);
    }
    /// Every texel's value, each exp or tanh evaluated once (not once per point that reads it).
    std::vector<Vec3d> SigmaTexelValues() const;
    std::vector<Vec3d> RotationTexelValues() const;
    double Gain(size_t light, int c) const { return std::exp(raw_[gain_offset() + 3 * light + size_t(c)]); }
    /// `light` (the capture's light number `index`) with its fitted gain applied, as renders take it.
    capture::PointLight GainedLight(const capture::PointLight& light, size_t index) const {
        capture::PointLight l = light;
        for (int c = 0; c < 3; ++c) l.intensity[size_t(c)] *= Gain(index, c);
        return l;
    }

    /// The head's linear Lambertian albedo, each channel in (0, 1).
    Vec3d HeadAlbedo() const {
        const ParamInfo& info = InfoOf(ParamId::kHeadAlbedo);
        return {ToPhysical(info, raw_[head_offset()], 0), ToPhysical(info, raw_[head_offset() + 1], 0),
                ToPhysical(info, raw_[head_offset() + 2], 0)};
    }
    double HeadAlbedoJacobian(int c) const {
        return Jacobian(InfoOf(ParamId::kHeadAlbedo), raw_[head_offset() + size_t(c)], 0);
    }
    /// Sets the albedo, each channel clamped into the open range.
    void SetHeadAlbedo(const Vec3d& albedo);

    Vec3d SigmaAt(const Stencil& s) const;

    /// The renderer's material: globals plus per-point sigma_a and rotation from the volumes at
    /// the strands' (u, v, w).
    render::HairMaterial ToMaterial(const std::vector<Vec3f>& point_uvw) const;
    /// The same with each point's stencils given (a fit's are fixed: (u, v, w) never change).
    render::HairMaterial ToMaterial(const std::vector<Vec3f>& point_uvw, const std::vector<Stencil>& sigma_stencils,
                                    const std::vector<Stencil>& rotation_stencils) const;

    static constexpr double kBetaMin = 0.02, kBetaMax = 0.98, kAlphaMax = 8.0, kEtaMin = 1.3, kEtaMax = 1.9;
    static constexpr double kAlbedoMin = 0.001, kAlbedoMax = 0.999;
    double max_rotation_radians() const { return max_rotation_; }

private:
    VolumeSize sigma_size_, rotation_size_;
    size_t lights_ = 0;
    double max_rotation_ = 0.1;
    std::vector<double> raw_;
};

}  // namespace groomlight::stage1
