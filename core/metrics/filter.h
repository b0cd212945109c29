// Separable convolution of one image plane, shared by SSIM's window and FLIP's filters.
#pragma once

#include <cstddef>
#include <vector>

namespace groomlight::metrics {

/// One channel, row-major.
using std::size_t;

struct Plane {
    int width = 0, height = 0;
    std::vector<double> v;
    Plane(int w, int h) : width(w), height(h), v(size_t(w) * size_t(h), 0.0) {}
    double& at(int x, int y) { return v[size_t(y) * size_t(width) + size_t(x)]; }
    double at(int x, int y) const { return v[size_t(y) * size_t(width) + size_t(x)]; }
};

/// `in` filtered by kx along rows and ky along columns (odd lengths, centred), borders clamped
/// to the edge. Where a kernel lies inside the image this is the 'valid' filter.
Plane ConvolveSeparable(const Plane& in, const std::vector<double>& kx, const std::vector<double>& ky);

/// exp(-x^2 / (2 sigma^2)) for x in [-radius, radius], normalised to sum 1.
std::vector<double> GaussianKernel(double sigma, int radius);

}  // namespace groomlight::metrics
