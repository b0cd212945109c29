// SSIM (Wang, Bovik, Sheikh, Simoncelli, IEEE TIP 2004) on display images (display.h): 11x11
// Gaussian window of sigma 1.5, K1 = 0.01, K2 = 0.03, L = 1. The map is Wang's 'valid' one (the
// window wholly inside the image, no padding, no pre-downsampling); it is computed per RGB
// channel and averaged over the channels and the masked pixels at least 5 pixels from the border.
#pragma once

#include "core/base/status.h"
#include "core/capture/image_io.h"

namespace groomlight::metrics {

/// Mean SSIM in the mask (an empty mask: every pixel). Errors when the images are smaller than
/// the window or no masked pixel has the whole window inside the image.
StatusOr<double> MaskedSsim(const capture::Image& a, const capture::Image& b, const capture::Image& mask);

}  // namespace groomlight::metrics
