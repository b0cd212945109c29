// The figures every benchmark prints: medians of repeated runs and the process's peak memory.
#pragma once

#include <sys/resource.h>

#include <algorithm>
#include <vector>

namespace groomlight::bench {

inline double Median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

/// Peak resident memory of this process so far, in MiB.
inline double PeakRssMiB() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return double(u.ru_maxrss) / 1024.0;
}

}  // namespace groomlight::bench
