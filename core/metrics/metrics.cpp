#include "core/metrics/metrics.h"

#include <cmath>
#include <limits>

#include "core/metrics/display.h"
#include "core/metrics/flip.h"
#include "core/metrics/ssim.h"

namespace groomlight::metrics {

StatusOr<MaskedSums> SumMaskedError(const capture::Image& a, const capture::Image& b, const capture::Image& mask,
                                    PixelShare rows) {
    GROOMLIGHT_RETURN_IF_ERROR(CheckComparable(a, b, mask, "metrics"));
    MaskedSums sums;
    size_t pixels = 0;
    for (int y = 0; y < a.height; ++y) {
        if (!rows.OwnsRow(y)) continue;
        for (int x = 0; x < a.width; ++x) {
            if (!Masked(mask, x, y)) continue;
            ++pixels;
            for (int c = 0; c < 3; ++c)
                sums.squared_error += std::pow(double(a.at(x, y, c)) - double(b.at(x, y, c)), 2);
        }
    }
    sums.pixels = double(pixels);
    return sums;
}

MaskedError FromSums(const MaskedSums& sums, double peak) {
    MaskedError out;
    out.pixels = size_t(sums.pixels);
    out.mse = sums.squared_error / (3.0 * sums.pixels);
    out.psnr_db = out.mse > 0 ? 10.0 * std::log10(peak * peak / out.mse) : std::numeric_limits<double>::infinity();
    return out;
}

StatusOr<MaskedError> CompareMasked(const capture::Image& a, const capture::Image& b, const capture::Image& mask,
                                    double peak) {
    GROOMLIGHT_ASSIGN_OR_RETURN(MaskedSums sums, SumMaskedError(a, b, mask));
    return FromSums(sums, peak);
}

StatusOr<DisplayScores> CompareDisplay(const capture::Image& linear_reference, const capture::Image& linear_test,
                                       const capture::Image& mask, size_t* non_finite) {
    GROOMLIGHT_RETURN_IF_ERROR(CheckComparable(linear_reference, linear_test, mask, "metrics"));
    capture::Image ref = DisplayImage(linear_reference, non_finite), test = DisplayImage(linear_test, non_finite);
    DisplayScores s;
    GROOMLIGHT_ASSIGN_OR_RETURN(MaskedError e, CompareMasked(ref, test, mask));
    s.psnr_db = e.psnr_db;
    GROOMLIGHT_ASSIGN_OR_RETURN(s.ssim, MaskedSsim(ref, test, mask));
    GROOMLIGHT_ASSIGN_OR_RETURN(s.flip, MaskedFlip(ref, test, mask));
    return s;
}

}  // namespace groomlight::metrics
