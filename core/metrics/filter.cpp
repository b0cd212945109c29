#include "core/metrics/filter.h"

#include <algorithm>
#include <cmath>

namespace groomlight::metrics {

Plane ConvolveSeparable(const Plane& in, const std::vector<double>& kx, const std::vector<double>& ky) {
    const int rx = int(kx.size() / 2), ry = int(ky.size() / 2);
    Plane rows(in.width, in.height), out(in.width, in.height);
    for (int y = 0; y < in.height; ++y)
        for (int x = 0; x < in.width; ++x) {
            double s = 0;
            for (int k = -rx; k <= rx; ++k) s += kx[size_t(k + rx)] * in.at(std::clamp(x + k, 0, in.width - 1), y);
            rows.at(x, y) = s;
        }
    for (int y = 0; y < in.height; ++y)
        for (int x = 0; x < in.width; ++x) {
            double s = 0;
            for (int k = -ry; k <= ry; ++k) s += ky[size_t(k + ry)] * rows.at(x, std::clamp(y + k, 0, in.height - 1));
            out.at(x, y) = s;
        }
    return out;
}

std::vector<double> GaussianKernel(double sigma, int radius) {
    std::vector<double> k(size_t(2 * radius + 1));
    double sum = 0;
    for (int i = -radius; i <= radius; ++i)
        sum += k[size_t(i + radius)] = std::exp(-double(i * i) / (2 * sigma * sigma));
    for (double& w : k) w /= sum;
    return k;
}

}  // namespace groomlight::metrics
