#include "core/metrics/ssim.h"

#include "core/base/strings.h"
#include "core/metrics/display.h"
#include "core/metrics/filter.h"

namespace groomlight::metrics {

StatusOr<double> MaskedSsim(const capture::Image& a, const capture::Image& b, const capture::Image& mask) {
    GROOMLIGHT_RETURN_IF_ERROR(CheckComparable(a, b, mask, "ssim"));
    constexpr int kRadius = 5;
    constexpr double kC1 = 0.01 * 0.01, kC2 = 0.03 * 0.03;
    if (a.width <= 2 * kRadius || a.height <= 2 * kRadius)
        return absl::InvalidArgumentError(
            StrCat("ssim: images of ", a.width, "x", a.height, " are smaller than the 11x11 window"));
    const std::vector<double> g = GaussianKernel(1.5, kRadius);
    double sum = 0;
    size_t count = 0;
    for (int c = 0; c < 3; ++c) {
        Plane x(a.width, a.height), y(a.width, a.height), xx = x, yy = x, xy = x;
        for (int j = 0; j < a.height; ++j)
            for (int i = 0; i < a.width; ++i) {
                double u = a.at(i, j, c), v = b.at(i, j, c);
                x.at(i, j) = u;
                y.at(i, j) = v;
                xx.at(i, j) = u * u;
                yy.at(i, j) = v * v;
                xy.at(i, j) = u * v;
            }
        Plane mx = ConvolveSeparable(x, g, g), my = ConvolveSeparable(y, g, g);
        Plane exx = ConvolveSeparable(xx, g, g), eyy = ConvolveSeparable(yy, g, g), exy = ConvolveSeparable(xy, g, g);
        for (int j = kRadius; j < a.height - kRadius; ++j)
            for (int i = kRadius; i < a.width - kRadius; ++i) {
                if (!Masked(mask, i, j)) continue;
                double ux = mx.at(i, j), uy = my.at(i, j);
                double sxx = exx.at(i, j) - ux * ux, syy = eyy.at(i, j) - uy * uy, sxy = exy.at(i, j) - ux * uy;
                sum += ((2 * ux * uy + kC1) * (2 * sxy + kC2)) / ((ux * ux + uy * uy + kC1) * (sxx + syy + kC2));
                ++count;
            }
    }
    if (count == 0) return absl::InvalidArgumentError("ssim: no masked pixel lies 5 pixels or more inside the image");
    return sum / double(count);
}

}  // namespace groomlight::metrics
