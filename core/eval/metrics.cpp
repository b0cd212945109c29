#include "core/eval/metrics.h"

#include <cmath>
#include <limits>

#include "core/base/strings.h"

namespace groomlight::eval {

StatusOr<MaskedError> CompareMasked(const capture::Image& a, const capture::Image& b,
                                    const capture::Image& mask, double peak) {
    if (a.width != b.width || a.height != b.height)
        return absl::InvalidArgumentError(StrCat("metrics: image sizes differ (", a.width, "x", a.height, " vs ",
                                                 b.width, "x", b.height, ")"));
    if (a.channels < 3 || b.channels < 3) return absl::InvalidArgumentError("metrics: need RGB images");
    bool use_mask = !mask.pixels.empty();
    if (use_mask && (mask.width != a.width || mask.height != a.height))
        return absl::InvalidArgumentError(StrCat("metrics: mask is ", mask.width, "x", mask.height, ", images are ",
                                                 a.width, "x", a.height));
    MaskedError out;
    double sum = 0;
    for (int y = 0; y < a.height; ++y) {
        for (int x = 0; x < a.width; ++x) {
            if (use_mask && !(mask.at(x, y, 0) > 0.5f)) continue;
            ++out.pixels;
            for (int c = 0; c < 3; ++c) sum += std::pow(double(a.at(x, y, c)) - double(b.at(x, y, c)), 2);
        }
    }
    if (out.pixels == 0) return absl::InvalidArgumentError("metrics: the mask selects no pixels");
    out.mse = sum / (3.0 * double(out.pixels));
    out.psnr_db = out.mse > 0 ? 10.0 * std::log10(peak * peak / out.mse) : std::numeric_limits<double>::infinity();
    return out;
}

}  // namespace groomlight::eval
