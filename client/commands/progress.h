// Progress bars of the CLI: redrawn in place on a terminal, one line per tenth of the work
// otherwise (logs, CI).
#pragma once

#include <string>

namespace groomlight::cli {

/// A PSNR as the CLI prints it: "31.25 dB" (two decimals).
std::string Db(double v);
/// What a progress event's PSNR measures: stage 1 validates on re-weighted estimates of the
/// held-out frames; stage 2 selects on training frames it held back from its solve, and its
/// "evaluate" phase scores the held-out frames.
std::string HeldOutLabel(const std::string& stage);

void DrawBar(bool tty, const std::string& label, int step, int total, const std::string& detail, double elapsed_s,
             double eta_s);

}  // namespace groomlight::cli
