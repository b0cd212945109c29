// The figures every benchmark prints: medians of repeated runs and the process's peak memory.
#pragma once

#include <algorithm>
#include <vector>

#include "core/base/process_memory.h"

namespace groomlight::bench {

inline double Median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

using groomlight::PeakRssMiB;

}  // namespace groomlight::bench
