// The process's own resource figures, for the metrics a fit records and the benchmarks print.
#pragma once

#include <sys/resource.h>

namespace groomlight {

/// Peak resident memory of this process so far, in MiB.
inline double PeakRssMiB() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return double(u.ru_maxrss) / 1024.0;
}

}  // namespace groomlight
