#include "core/synth/imperfection.h"

#include <cmath>

#include "core/base/rng.h"

namespace groomlight::synth {

constexpr double kPi = 3.14159265358979323846;

geometry::StrandSet PerturbStrandTangents(const geometry::StrandSet& strands, double degrees, double wavelength,
                                          uint64_t seed, double coherence_length) {
    geometry::StrandSet out = strands;
    if (degrees <= 0) return out;
    // d(s) = A (sin(k s + p1) - sin p1) n1 + A (sin(k s + p2) - sin p2) n2, zero at the root. Each
    // term has RMS slope A k / sqrt 2 and they are orthogonal, so the RMS tangent turn is A k.
    // The phases vary smoothly with the root position (over `coherence_length`), so that
    // neighbouring strands share their error as a reconstruction's systematic error would, and
    // a scalp-aligned corrective volume can learn it.
    double k = 2 * kPi / wavelength;
    double amplitude = std::tan(degrees * kPi / 180) / k;
    Pcg32 field(HashCombine(seed, 0x6669656c64ULL));
    auto random_unit = [&] {
        Vec3d v(field.NextGaussian(), field.NextGaussian(), field.NextGaussian());
        return Normalize(v);
    };
    Vec3d a1 = random_unit(), a2 = random_unit();
    double c1 = 2 * kPi * field.NextDouble(), c2 = 2 * kPi * field.NextDouble();
    double kr = 2 * kPi / coherence_length;
    for (size_t s = 0; s < strands.num_strands(); ++s) {
        uint32_t b = strands.offsets[s], e = strands.offsets[s + 1];
        Vec3d axis = Normalize(Vec3d(strands.points[e - 1] - strands.points[b]));
        if (!IsFinite(axis)) continue;
        Vec3d helper = std::abs(axis.x) < 0.9 ? Vec3d(1, 0, 0) : Vec3d(0, 1, 0);
        Vec3d n1 = Normalize(Cross(axis, helper)), n2 = Cross(axis, n1);
        Vec3d root(strands.points[b]);
        double p1 = kr * Dot(root, a1) + c1, p2 = kr * Dot(root, a2) + c2;
        double arc = 0;
        for (uint32_t p = b; p < e; ++p) {
            if (p > b) arc += Length(Vec3d(strands.points[p] - strands.points[p - 1]));
            Vec3d d = n1 * (amplitude * (std::sin(k * arc + p1) - std::sin(p1))) +
                n2 * (amplitude * (std::sin(k * arc + p2) - std::sin(p2)));
            out.points[p] = Vec3f(Vec3d(strands.points[p]) + d);
        }
    }
    return out;
}

double MeanSegmentAngleDegrees(const geometry::StrandSet& a, const geometry::StrandSet& b) {
    double sum = 0;
    size_t n = 0;
    for (size_t s = 0; s < a.num_strands(); ++s) {
        for (uint32_t p = a.offsets[s]; p + 1 < a.offsets[s + 1]; ++p) {
            Vec3d ta = Normalize(Vec3d(a.points[p + 1] - a.points[p])),
                  tb = Normalize(Vec3d(b.points[p + 1] - b.points[p]));
            if (!IsFinite(ta) || !IsFinite(tb)) continue;
            sum += std::acos(std::clamp(Dot(ta, tb), -1.0, 1.0)) * 180 / kPi;
            ++n;
        }
    }
    return n ? sum / double(n) : 0.0;
}

std::vector<capture::PointLight> PerturbLights(const std::vector<capture::PointLight>& lights, double position_sd,
                                               double intensity_rel_sd, uint64_t seed) {
    std::vector<capture::PointLight> out = lights;
    for (size_t i = 0; i < out.size(); ++i) {
        Pcg32 rng(HashCombine(seed, i));
        Vec3d dp(rng.NextGaussian(), rng.NextGaussian(), rng.NextGaussian());
        Vec3d di(rng.NextGaussian(), rng.NextGaussian(), rng.NextGaussian());
        out[i].position += dp * position_sd;
        for (size_t c = 0; c < 3; ++c) out[i].intensity[c] *= std::max(0.05, 1 + intensity_rel_sd * di[c]);
    }
    return out;
}

void AddSensorNoise(capture::Image& image, const SensorNoise& noise, uint64_t seed) {
    int channels = std::min(3, image.channels);
    for (int y = 0; y < image.height; ++y) {
        for (int x = 0; x < image.width; ++x) {
            Pcg32 rng(HashCombine(seed, uint64_t(y) * uint64_t(image.width) + uint64_t(x)));
            for (int c = 0; c < channels; ++c) {
                float& v = image.at(x, y, c);
                v = float(v + noise.Sigma(v) * rng.NextGaussian());
            }
        }
    }
}

}  // namespace groomlight::synth
