#include "core/metrics/display.h"

#include <algorithm>
#include <cmath>

#include "core/base/strings.h"

namespace groomlight::metrics {

capture::Image DisplayImage(const capture::Image& linear, size_t* non_finite) {
    capture::Image out(linear.width, linear.height, 3);
    const size_t n = size_t(linear.width) * size_t(linear.height);
    for (size_t i = 0; i < n; ++i) {
        for (size_t c = 0; c < 3; ++c) {
            float v = linear.channels > int(c) ? linear.pixels[i * size_t(linear.channels) + c] : 0.f;
            if (!std::isfinite(v)) {
                if (non_finite) ++*non_finite;
                v = 0.f;
            }
            out.pixels[3 * i + c] = capture::LinearToSrgb(std::clamp(v, 0.f, 1.f));
        }
    }
    return out;
}

Status CheckComparable(const capture::Image& a, const capture::Image& b, const capture::Image& mask, const char* what) {
    if (a.width != b.width || a.height != b.height)
        return absl::InvalidArgumentError(
            StrCat(what, ": image sizes differ (", a.width, "x", a.height, " vs ", b.width, "x", b.height, ")"));
    if (a.channels < 3 || b.channels < 3) return absl::InvalidArgumentError(StrCat(what, ": need RGB images"));
    if (mask.pixels.empty()) return absl::OkStatus();
    if (mask.width != a.width || mask.height != a.height)
        return absl::InvalidArgumentError(
            StrCat(what, ": mask is ", mask.width, "x", mask.height, ", images are ", a.width, "x", a.height));
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x)
            if (Masked(mask, x, y)) return absl::OkStatus();
    return absl::InvalidArgumentError(StrCat(what, ": the mask selects no pixels"));
}

}  // namespace groomlight::metrics
