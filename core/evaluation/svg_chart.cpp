#include "core/evaluation/svg_chart.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace groomlight::evaluation {
namespace {

struct Range {
    double lo = std::numeric_limits<double>::infinity(), hi = -std::numeric_limits<double>::infinity();
    void Add(double v) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    bool empty() const { return !(lo <= hi); }
    // A flat range is widened so that it still maps to a line across the plot.
    void Pad() {
        if (hi - lo < 1e-12 * std::max(1.0, std::abs(hi))) {
            lo -= 0.5 * std::max(1e-6, std::abs(lo) * 0.05);
            hi += 0.5 * std::max(1e-6, std::abs(hi) * 0.05);
        }
    }
};

// A tick label with enough digits to tell ticks `step` apart.
std::string Format(double v, double step) {
    char b[32];
    const double magnitude = std::max(std::abs(v), std::abs(step));
    if (magnitude >= 1e5 || magnitude < 1e-3) std::snprintf(b, sizeof b, "%.3g", v);
    else std::snprintf(b, sizeof b, "%.*f", std::clamp(int(std::ceil(-std::log10(step))) + 1, 0, 6), v);
    return b;
}

// Placement of the plot area inside the chart.
struct Frame {
    double left = 64, right = 16, top = 28, bottom = 44;
    double width, height;
    Range x, y;
    bool log_y;
    double X(double v) const { return left + (v - x.lo) / (x.hi - x.lo) * (width - left - right); }
    double Y(double v) const {
        const double t = log_y ? std::log10(v) : v;
        return height - bottom - (t - y.lo) / (y.hi - y.lo) * (height - top - bottom);
    }
};

bool Usable(const ChartSpec& spec, double y) { return std::isfinite(y) && (!spec.log_y || y > 0); }

std::string Axes(const Frame& f, const ChartSpec& spec) {
    std::string s;
    char b[256];
    std::snprintf(b, sizeof b, "<rect x='%.1f' y='%.1f' width='%.1f' height='%.1f' fill='none' stroke='#888'/>", f.left,
                  f.top, f.width - f.left - f.right, f.height - f.top - f.bottom);
    s += b;
    for (int i = 0; i <= 4; ++i) {
        const double xv = f.x.lo + (f.x.hi - f.x.lo) * i / 4, yt = f.y.lo + (f.y.hi - f.y.lo) * i / 4;
        const double yv = f.log_y ? std::pow(10.0, yt) : yt;
        const double x_step = (f.x.hi - f.x.lo) / 4;
        const double y_step = f.log_y ? yv * (std::pow(10.0, (f.y.hi - f.y.lo) / 4) - 1) : (f.y.hi - f.y.lo) / 4;
        std::snprintf(b, sizeof b, "<text x='%.1f' y='%.1f' text-anchor='middle'>%s</text>", f.X(xv),
                      f.height - f.bottom + 14, Format(xv, x_step).c_str());
        s += b;
        std::snprintf(b, sizeof b, "<text x='%.1f' y='%.1f' text-anchor='end'>%s</text>", f.left - 4, f.Y(yv) + 4,
                      Format(yv, y_step).c_str());
        s += b;
    }
    std::snprintf(b, sizeof b, "<text x='%.1f' y='%.1f' text-anchor='middle'>", (f.left + f.width - f.right) / 2,
                  f.height - 8);
    s += b + EscapeHtml(spec.x_label) + "</text>";
    std::snprintf(b, sizeof b, "<text x='12' y='%.1f' text-anchor='middle' transform='rotate(-90 12 %.1f)'>",
                  f.height / 2, f.height / 2);
    s += b + EscapeHtml(spec.y_label + (spec.log_y ? " (log scale)" : "")) + "</text>";
    return s;
}

std::string Series(const Frame& f, const ChartSpec& spec, const ChartSeries& c, size_t index) {
    std::string s, path;
    char b[160];
    for (size_t i = 0; i < std::min(c.x.size(), c.y.size()); ++i) {
        if (!std::isfinite(c.x[i]) || !Usable(spec, c.y[i])) continue;
        if (c.points) {
            std::snprintf(b, sizeof b, "<circle cx='%.1f' cy='%.1f' r='3.5' fill='%s'/>", f.X(c.x[i]), f.Y(c.y[i]),
                          c.colour.c_str());
            s += b;
        } else {
            std::snprintf(b, sizeof b, "%s%.1f,%.1f", path.empty() ? "M" : " L", f.X(c.x[i]), f.Y(c.y[i]));
            path += b;
        }
    }
    if (!path.empty()) s += "<path d='" + path + "' fill='none' stroke='" + c.colour + "' stroke-width='1.5'/>";
    // The legend sits above the plot (Frame::top leaves room), where it hides no point.
    std::snprintf(b, sizeof b, "<rect x='%.1f' y='%.1f' width='10' height='10' fill='%s'/><text x='%.1f' y='%.1f'>",
                  f.left + 8, 24 + 14.0 * double(index), c.colour.c_str(), f.left + 22, 33 + 14.0 * double(index));
    return s + b + EscapeHtml(c.name) + "</text>";
}

}  // namespace

std::string EscapeHtml(const std::string& text) {
    std::string out;
    for (char c : text) {
        switch (c) {
            case '&': out += "&amp;"; break;
            case '<': out += "&lt;"; break;
            case '>': out += "&gt;"; break;
            case '"': out += "&quot;"; break;
            case '\'': out += "&#39;"; break;
            default: out += c;
        }
    }
    return out;
}

std::string ChartSvg(const ChartSpec& spec) {
    Frame f;
    f.width = spec.width;
    f.height = spec.height;
    f.log_y = spec.log_y;
    f.top = 30 + 14.0 * double(spec.series.size());
    for (const ChartSeries& c : spec.series)
        for (size_t i = 0; i < std::min(c.x.size(), c.y.size()); ++i)
            if (std::isfinite(c.x[i]) && Usable(spec, c.y[i])) {
                f.x.Add(c.x[i]);
                f.y.Add(spec.log_y ? std::log10(c.y[i]) : c.y[i]);
            }
    char head[200];
    std::snprintf(head, sizeof head,
                  "<svg xmlns='http://www.w3.org/2000/svg' width='%d' height='%d' font-family='sans-serif' "
                  "font-size='11'>",
                  spec.width, spec.height);
    std::string s = head;
    s += "<text x='" + std::to_string(spec.width / 2) + "' y='16' text-anchor='middle' font-weight='bold'>" +
        EscapeHtml(spec.title) + "</text>";
    if (f.x.empty()) return s + "<text x='20' y='60'>no finite values to plot</text></svg>";
    f.x.Pad();
    f.y.Pad();
    s += Axes(f, spec);
    for (size_t i = 0; i < spec.series.size(); ++i) s += Series(f, spec, spec.series[i], i);
    return s + "</svg>";
}

}  // namespace groomlight::evaluation
