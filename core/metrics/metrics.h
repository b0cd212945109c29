// Image metrics restricted to a mask (hair pixels). Every reported metric of the project (noise
// floors, held-out scores) goes through these, so they are comparable: MSE and PSNR on any
// images (the fits' linear scores), and PSNR, SSIM and FLIP on what a viewer sees (display.h),
// which the evaluation reports.
#pragma once

#include "core/base/pixel_share.h"
#include "core/base/status.h"
#include "core/capture/image_io.h"

namespace groomlight::metrics {

struct MaskedError {
    double mse = 0;  ///< mean squared error over masked pixels and the RGB channels
    double psnr_db = 0;  ///< 10 log10(peak^2 / mse); +inf when mse == 0
    size_t pixels = 0;  ///< masked pixels compared
};

/// Compares the first three channels of `a` and `b` where `mask` (one channel, > 0.5) is set;
/// an empty mask image means every pixel. Errors name the mismatching sizes.
StatusOr<MaskedError> CompareMasked(const capture::Image& a, const capture::Image& b, const capture::Image& mask,
                                    double peak = 1.0);

/// The sums behind CompareMasked over the rows `rows` owns, which the ranks of a data-parallel
/// fit add up before FromSums.
struct MaskedSums {
    double squared_error = 0;  ///< over the masked pixels and the RGB channels
    double pixels = 0;
};
StatusOr<MaskedSums> SumMaskedError(const capture::Image& a, const capture::Image& b, const capture::Image& mask,
                                    PixelShare rows = {});
MaskedError FromSums(const MaskedSums& sums, double peak = 1.0);

/// Independent renders A and B of one frame, each with noise variance s^2: their difference has
/// variance 2 s^2, so the PSNR of (A+B)/2 against the noise-free image is the pair PSNR plus
/// 10 log10(4) = 6.02 dB.
inline double AveragedPairFloorDb(double pair_psnr_db) { return pair_psnr_db + 6.0206; }

/// PSNR (peak 1), SSIM and FLIP of the display images of two linear images (already at the
/// capture's exposure). Non-finite pixels count as black and are added to `non_finite`.
struct DisplayScores {
    double psnr_db = 0, ssim = 0, flip = 0;
};
StatusOr<DisplayScores> CompareDisplay(const capture::Image& linear_reference, const capture::Image& linear_test,
                                       const capture::Image& mask, size_t* non_finite = nullptr);

}  // namespace groomlight::metrics
