#include "client/commands/progress.h"

#include <algorithm>
#include <cmath>
#include <iostream>

#include "core/base/strings.h"

namespace groomlight::cli {

std::string Db(double v) { return StrCat(std::round(v * 100) / 100, " dB"); }

// A redrawn bar on a terminal; one line per tenth of the work in a log file.
void DrawBar(bool tty, const std::string& label, int step, int total, const std::string& detail, double elapsed_s,
             double eta_s) {
    if (total <= 0) return;
    int bar = 30 * std::clamp(step, 0, total) / total;
    std::cerr << (tty ? "\r" : "") << label << " [" << std::string(size_t(bar), '#')
              << std::string(size_t(30 - bar), ' ') << "] " << step << "/" << total << " " << detail << ", "
              << int(elapsed_s) << " s, ETA " << int(eta_s) << " s   " << (tty ? "" : "\n") << std::flush;
}

std::string HeldOutLabel(const std::string& stage) {
    if (stage.rfind("stage 1", 0) == 0) return "held-out frames (estimate)";
    if (stage == "stage 2: evaluate") return "held-out frames";  // the test frames, fresh renders
    return "held-back frames";
}

}  // namespace groomlight::cli
