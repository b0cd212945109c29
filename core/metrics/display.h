// What a viewer of a frame sees, the space PSNR, SSIM and FLIP are reported in: the linear
// image (already at the capture's exposure), clamped to [0, 1] and sRGB-encoded. Scoring in
// linear radiance would weigh the bright highlights and ignore the dark hair a viewer sees.
#pragma once

#include "core/base/status.h"
#include "core/capture/image_io.h"

namespace groomlight::metrics {

/// RGB (3 channels) from the first three channels of `linear`, each clamp(x, 0, 1) then sRGB
/// (IEC 61966-2-1). Non-finite values count as 0 and are added to `non_finite` when given.
capture::Image DisplayImage(const capture::Image& linear, size_t* non_finite = nullptr);

/// Checks the two images and the mask agree in size (an empty mask means every pixel) and that
/// the mask selects a pixel. `what` names the metric in the error.
Status CheckComparable(const capture::Image& a, const capture::Image& b, const capture::Image& mask, const char* what);

/// True where `mask` is empty (no mask) or its first channel is > 0.5.
inline bool Masked(const capture::Image& mask, int x, int y) { return mask.pixels.empty() || mask.at(x, y, 0) > 0.5f; }

}  // namespace groomlight::metrics
