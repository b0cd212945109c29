// Image metrics on linear images, restricted to a mask (hair pixels). Every reported metric of
// the project (noise floors, held-out scores) goes through these, so they are comparable.
#pragma once

#include "core/base/status.h"
#include "core/capture/image_io.h"

namespace groomlight::eval {

struct MaskedError {
    double mse = 0;        ///< mean squared error over masked pixels and the RGB channels
    double psnr_db = 0;    ///< 10 log10(peak^2 / mse); +inf when mse == 0
    size_t pixels = 0;     ///< masked pixels compared
};

/// Compares the first three channels of `a` and `b` where `mask` (one channel, > 0.5) is set;
/// an empty mask image means every pixel. Errors name the mismatching sizes.
StatusOr<MaskedError> CompareMasked(const capture::Image& a, const capture::Image& b,
                                    const capture::Image& mask, double peak = 1.0);

/// Independent renders A and B of one frame, each with noise variance s^2: their difference has
/// variance 2 s^2, so the PSNR of (A+B)/2 against the noise-free image is the pair PSNR plus
/// 10 log10(4) = 6.02 dB.
inline double AveragedPairFloorDb(double pair_psnr_db) { return pair_psnr_db + 6.0206; }

}  // namespace groomlight::eval
