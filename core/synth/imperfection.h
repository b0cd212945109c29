// What makes a capture imperfect, each knob settable to zero: the reference strands differ from
// the rendered ones by smooth tangent perturbations, the written lights carry calibration error,
// and the images carry sensor noise.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/geometry/strands.h"

namespace groomlight::synth {

/// Displaces every strand (metres) by a smooth sum of two sines across it, zero at the root,
/// with amplitude A chosen so that the tangent turns by about `degrees` (RMS): A = tan(degrees)
/// wavelength / (2 pi), so 3 degrees over 4 cm moves points by at most 2 sqrt(2) A = 1.2 mm.
/// degrees == 0 returns the strands unchanged.
/// The phases vary smoothly with the root position over `coherence_length` (metres), so that
/// neighbouring strands share their error (a reconstruction's systematic error).
geometry::StrandSet PerturbStrandTangents(const geometry::StrandSet& strands, double degrees, double wavelength,
                                          uint64_t seed, double coherence_length = 0.1);

/// Mean angle in degrees between corresponding segments of two strand sets of equal shape.
double MeanSegmentAngleDegrees(const geometry::StrandSet& a, const geometry::StrandSet& b);

/// Calibration error of the written lights: Gaussian position error (metres per axis) and
/// relative intensity error per channel.
std::vector<capture::PointLight> PerturbLights(const std::vector<capture::PointLight>& lights, double position_sd,
                                               double intensity_rel_sd, uint64_t seed);

struct SensorNoise {
    double photons_per_unit = 0;  ///< shot noise variance = value / photons_per_unit (0 = none)
    double read_noise = 0;  ///< standard deviation, image units
    /// Standard deviation of the noise at a (noise-free) image value.
    double Sigma(double value) const {
        double shot = photons_per_unit > 0 ? std::max(value, 0.0) / photons_per_unit : 0.0;
        return std::sqrt(shot + read_noise * read_noise);
    }
};

/// Adds Gaussian-approximated shot noise plus read noise to the RGB channels, from a stream per
/// (seed, pixel) so that it is deterministic. Values are not clamped (a dark frame can be
/// negative, as a black-level-subtracted raw is).
void AddSensorNoise(capture::Image& image, const SensorNoise& noise, uint64_t seed);

}  // namespace groomlight::synth
