// Small self-contained SVG charts for the fit report: lines or points over a shared x axis,
// with ticks, axis labels and a legend. No scripts, no external resources.
#pragma once

#include <string>
#include <vector>

namespace groomlight::evaluation {

struct ChartSeries {
    std::string name, colour = "#1f77b4";
    std::vector<double> x, y;
    bool points = false;  ///< markers instead of a line
};

struct ChartSpec {
    std::string title, x_label, y_label;
    bool log_y = false;  ///< non-positive values are left out
    int width = 560, height = 300;
    std::vector<ChartSeries> series;
};

/// The chart as an <svg> element; a chart with no finite point says so in its place.
std::string ChartSvg(const ChartSpec& spec);

/// `text` with &, <, > and quotes escaped, for HTML and SVG.
std::string EscapeHtml(const std::string& text);

}  // namespace groomlight::evaluation
