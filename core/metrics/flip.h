// LDR-FLIP (Andersson et al., HPG 2020), reimplemented from its published description
// (../shared/reference/formats.md 3.3) on display images (sRGB in [0, 1], display.h): a colour
// difference after the eye's contrast sensitivity (HyAB in Hunt-adjusted CIELAB of CSF-filtered
// YCxCz), raised to the power of a feature difference (edges and points of luminance). Per-pixel
// error in [0, 1]; 0 for identical images.
#pragma once

#include "core/base/status.h"
#include "core/capture/image_io.h"

namespace groomlight::metrics {

struct FlipOptions {
    /// Observer at 0.7 m from a 0.7 m wide monitor of 3840 pixels: 0.7 x 3840 / 0.7 x pi / 180.
    double pixels_per_degree = 67.0206;
};

/// Per-pixel FLIP error (one channel) between a reference and a test image.
StatusOr<capture::Image> FlipErrorMap(const capture::Image& reference, const capture::Image& test,
                                      const FlipOptions& options = {});

/// Mean FLIP error over the mask (an empty mask: every pixel).
StatusOr<double> MaskedFlip(const capture::Image& reference, const capture::Image& test, const capture::Image& mask,
                            const FlipOptions& options = {});

}  // namespace groomlight::metrics
