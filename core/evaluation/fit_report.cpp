#include "core/evaluation/fit_report.h"

#include <absl/strings/escaping.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/strings.h"
#include "core/bundle/asset_bundle.h"
#include "core/capture/image_io.h"
#include "core/capture/manifest.h"
#include "core/evaluation/svg_chart.h"

namespace groomlight::evaluation {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

// A contact-sheet row: the frame's scores and its images (file names under images/).
struct SheetRow {
    FrameEval frame;
    std::string capture_png, prediction_png, error_png;
};

// |display(capture) - display(prediction)| (mean over RGB) times the gain in the mask, on a
// black-red-yellow-white ramp; outside the mask dark grey.
capture::Image ErrorMap(const FrameImages& im, double gain) {
    const int w = im.observed.width, h = im.observed.height;
    capture::Image e(w, h, 3);
    auto display = [](float v) { return capture::LinearToSrgb(std::clamp(v, 0.f, 1.f)); };
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            if (im.mask.at(x, y, 0) < 0.5f) {
                for (int c = 0; c < 3; ++c) e.at(x, y, c) = 0.08f;
                continue;
            }
            double d = 0;
            for (int c = 0; c < 3; ++c)
                d += std::abs(display(im.observed.at(x, y, c)) - display(im.prediction.at(x, y, c)));
            const double v = std::min(1.0, gain * d / 3);
            e.at(x, y, 0) = float(std::min(1.0, 3 * v));
            e.at(x, y, 1) = float(std::clamp(3 * v - 1, 0.0, 1.0));
            e.at(x, y, 2) = float(std::clamp(3 * v - 2, 0.0, 1.0));
        }
    return e;
}

// `count` frames spread evenly over `scored` (all of them when there are fewer).
std::vector<size_t> SheetFrames(const std::vector<size_t>& scored, int count) {
    std::vector<size_t> chosen;
    const size_t n = std::min(scored.size(), size_t(std::max(0, count)));
    for (size_t k = 0; k < n; ++k) chosen.push_back(scored[(2 * k + 1) * scored.size() / (2 * n)]);
    return chosen;
}

// ---- HTML pieces ----

std::string Fixed(double v, int digits) {
    if (!std::isfinite(v)) return "&mdash;";
    char b[64];
    std::snprintf(b, sizeof b, "%.*f", digits, v);
    return b;
}

// A cell holding a number of eval's report, tagged with its JSON pointer in `eval --json` and
// its exact value, so that a reader (and the test) can check the page against eval.
std::string EvalCell(const std::string& pointer, double v, int digits) {
    char exact[40];
    std::snprintf(exact, sizeof exact, "%.17g", v);
    return StrCat("<td data-eval='", pointer, "' data-value='", std::isfinite(v) ? exact : "null", "'>",
                  Fixed(v, digits), "</td>");
}

std::string ScoreCells(const std::string& pointer, const metrics::DisplayScores& s) {
    return EvalCell(pointer + "/psnr_db", s.psnr_db, 2) + EvalCell(pointer + "/ssim", s.ssim, 4) +
        EvalCell(pointer + "/flip", s.flip, 4);
}

std::string Row(const std::vector<std::string>& cells) {
    std::string s = "<tr>";
    for (const std::string& c : cells) s += "<td>" + c + "</td>";
    return s + "</tr>\n";
}

std::string DataUri(const fs::path& png) {
    auto bytes = ReadFileBytes(png);
    if (!bytes.ok()) return "";
    return "data:image/png;base64," +
        absl::Base64Escape(absl::string_view(reinterpret_cast<const char*>(bytes->data()), bytes->size()));
}

std::string FrameKind(const FrameEval& f) {
    return f.novel_view && f.novel_light ? "novel view and light"
        : f.novel_view                   ? "novel view"
        : f.novel_light                  ? "novel light"
                                         : "training";
}

const json& At(const json& doc, const char* pointer) {
    static const json kNull;
    const json::json_pointer p(pointer);
    return doc.contains(p) ? doc.at(p) : kNull;
}

// A JSON value as page text: strings without their quotes.
std::string Text(const json& v) { return EscapeHtml(v.is_string() ? v.get<std::string>() : v.dump()); }

double Number(const json& doc, const char* pointer) {
    const json& v = At(doc, pointer);
    return v.is_number() ? v.get<double>() : std::nan("");
}

std::vector<double> Numbers(const json& v) {
    std::vector<double> out;
    if (v.is_array())
        for (const json& x : v) out.push_back(x.is_number() ? x.get<double>() : std::nan(""));
    return out;
}

std::vector<double> Count(size_t n, double first = 1) {
    std::vector<double> x(n);
    for (size_t i = 0; i < n; ++i) x[i] = first + double(i);
    return x;
}

}  // namespace

namespace {

std::string QualitySection(const EvalReport& r) {
    std::string s =
        "<h2>Held-out quality</h2>\n<p>Frames the fit never trained on (test cameras and test lights), each "
        "rendered twice with independent seeds. <b>Score</b>: the mean of the two renders against the capture. "
        "<b>Prediction floor</b>: render against render; a score at its floor cannot be told from render noise. "
        "<b>Truth floor</b>: two renders of the truth (synthetic captures only). PSNR, SSIM and FLIP on exposed, "
        "[0,1]-clamped, sRGB-encoded images in the hair mask; linear PSNR as the fits score.</p>\n"
        "<table><tr><th>frames</th><th>n</th><th>PSNR dB</th><th>SSIM</th><th>FLIP</th><th>linear PSNR dB</th>"
        "<th>floor PSNR</th><th>floor SSIM</th><th>floor FLIP</th><th>truth floor PSNR</th></tr>\n";
    const std::pair<const char*, const ScoreMeans*> groups[] = {
        {"mean", &r.all}, {"novel_lights", &r.novel_lights}, {"novel_views_known_lights", &r.novel_views_known_lights}};
    for (const auto& [key, m] : groups) {
        if (m->frames == 0) continue;
        const std::string p = StrCat("/", key);
        s += StrCat(
            "<tr><td>", key == std::string("mean") ? "all scored" : key, "</td>", EvalCell(p + "/frames", m->frames, 0),
            ScoreCells(p + "/score", m->score), EvalCell(p + "/linear_psnr_db", m->linear_psnr_db, 2),
            ScoreCells(p + "/prediction_floor", m->prediction_floor),
            m->truth_frames > 0 ? EvalCell(p + "/truth_floor/psnr_db", m->truth_floor.psnr_db, 2) : "<td>&mdash;</td>",
            "</tr>\n");
    }
    s += StrCat("</table>\n<p>", r.parameters, " fitted parameters",
                r.residual_only  ? " (residual alone)"
                    : r.residual ? " (stage 1 + residual)"
                                 : " (stage 1)",
                "; ", r.spp, " spp, ", r.bounces, " bounces per render.");
    if (r.non_finite > 0) s += StrCat(" <b>", r.non_finite, " non-finite rendered values were counted as black.</b>");
    return s + "</p>\n";
}

std::string SheetSection(const std::vector<SheetRow>& rows, size_t scored, double gain) {
    std::string s = StrCat("<h2>Contact sheet</h2>\n<p>", rows.size(), " of the ", scored,
                           " scored frames, spread over them. Error: |capture &minus; prediction| on display values "
                           "&times; ",
                           Fixed(gain, 0), " (black none, red, yellow, white at 1/", Fixed(gain, 0),
                           " or more); grey outside the hair mask.</p>\n"
                           "<table class='sheet'><tr><th>frame</th><th>capture</th><th>prediction</th>"
                           "<th>error</th></tr>\n");
    for (const SheetRow& row : rows) {
        const FrameEval& f = row.frame;
        std::string label = StrCat("frame ", f.frame, "<br>camera ", EscapeHtml(f.camera), "<br>light ",
                                   EscapeHtml(f.light), "<br>", FrameKind(f), "<br>PSNR ", Fixed(f.score.psnr_db, 2),
                                   " dB<br>floor ", Fixed(f.prediction_floor.psnr_db, 2), " dB");
        s += "<tr><td>" + label + "</td>";
        for (const std::string* png : {&row.capture_png, &row.prediction_png, &row.error_png})
            s += "<td><img alt='" + *png + "' src='" + *png + "'></td>";
        s += "</tr>\n";
    }
    return s + "</table>\n";
}

std::string FramesSection(const EvalReport& r) {
    std::string s =
        "<h2>Every scored frame</h2>\n<table><tr><th>frame</th><th>camera</th><th>light</th><th>kind</th>"
        "<th>PSNR dB</th><th>SSIM</th><th>FLIP</th><th>floor PSNR</th></tr>\n";
    for (size_t i = 0; i < r.frames.size(); ++i) {
        const FrameEval& f = r.frames[i];
        const std::string p = StrCat("/frames/", i);
        s += StrCat("<tr>", EvalCell(p + "/frame", double(f.frame), 0), "<td>", EscapeHtml(f.camera), "</td><td>",
                    EscapeHtml(f.light), "</td><td>", FrameKind(f), "</td>", ScoreCells(p + "/score", f.score),
                    EvalCell(p + "/prediction_floor/psnr_db", f.prediction_floor.psnr_db, 2), "</tr>\n");
    }
    return s + "</table>\n";
}

std::string CurvesSection(const json& doc) {
    std::string s = "<h2>Curves</h2>\n";
    const json& c1 = At(doc, "/curves/stage1");
    if (c1.is_null()) return s + "<p>This bundle records no curves (fitted before they were recorded).</p>\n";
    const std::vector<double> loss = Numbers(At(c1, "/batch_loss/values"));
    ChartSpec l{"stage 1: batch loss", "iteration", "loss", true};
    l.series.push_back({At(c1, "/batch_loss/what").get<std::string>(), "#1f77b4", Count(loss.size()), loss});
    ChartSpec v{"stage 1: validation", "iteration", "PSNR dB"};
    v.series.push_back({"held-out frames, re-weighted estimates", "#d62728", Numbers(At(c1, "/validation/iterations")),
                        Numbers(At(c1, "/validation/psnr_db")), true});
    s += "<p>Of " + EscapeHtml(At(c1, "/of").get<std::string>()) + ".</p>\n" + ChartSvg(l) + ChartSvg(v);
    const json& solve = At(doc, "/residual/metrics/solve_history");
    if (!solve.is_null()) {
        ChartSpec c{"stage 2: the chosen residual's solve", "CGLS iteration", "||Ax - b||^2 per row", true};
        c.series.push_back({"training frames", "#1f77b4", Numbers(solve["iterations"]), Numbers(solve["train_loss"])});
        c.series.push_back(
            {"held-back frames", "#d62728", Numbers(solve["iterations"]), Numbers(solve["heldout_loss"])});
        s += ChartSvg(c);
    }
    return s + "\n";
}

}  // namespace

namespace {

std::string ParameterTable(const bundle::AssetBundle& b, const json& doc) {
    const stage1::Stage1Params& p = b.stage1;
    Vec3d sigma_lo{1e300, 1e300, 1e300}, sigma_hi{0, 0, 0}, sigma_mean{0, 0, 0};
    const size_t texels = p.sigma_size().texels();
    for (size_t t = 0; t < texels; ++t)
        for (size_t c = 0; c < 3; ++c) {
            const double v = p.SigmaTexel(t, int(c));
            sigma_lo[c] = std::min(sigma_lo[c], v);
            sigma_hi[c] = std::max(sigma_hi[c], v);
            sigma_mean[c] += v / double(texels);
        }
    double rot_max = 0;
    for (size_t t = 0; t < p.rotation_size().texels(); ++t) {
        const double a = p.RotationTexel(t, 0), bb = p.RotationTexel(t, 1), c = p.RotationTexel(t, 2);
        rot_max = std::max(rot_max, std::sqrt(a * a + bb * bb + c * c) * 180 / M_PI);
    }
    auto rgb = [](const Vec3d& v) { return StrCat(Fixed(v[0], 3), ", ", Fixed(v[1], 3), ", ", Fixed(v[2], 3)); };
    auto size = [](const stage1::VolumeSize& s) {
        return StrCat(s.layers, " &times; ", s.height, " &times; ", s.width);
    };
    std::string s = "<h3>Parameters</h3>\n<table><tr><th>parameter</th><th>value</th></tr>\n";
    s += Row({"variant", Text(At(doc, "/provenance/variant"))});
    s += Row({"&beta;<sub>m</sub> (longitudinal roughness)", Fixed(p.beta_m(), 4)});
    s += Row({"&beta;<sub>n</sub> (azimuthal roughness)", Fixed(p.beta_n(), 4)});
    s += Row({"&alpha; (cuticle tilt, degrees)", Fixed(p.alpha_degrees(), 3)});
    s += Row({"&eta; (index of refraction)", Fixed(p.eta(), 4)});
    s += Row({"&sigma;<sub>a</sub> mean (RGB, per unit radius)", rgb(sigma_mean)});
    s += Row({"&sigma;<sub>a</sub> range over the volume", rgb(sigma_lo) + " to " + rgb(sigma_hi)});
    s += Row({"absorption volume (layers &times; height &times; width)", size(p.sigma_size())});
    s += Row({"rotation volume", size(p.rotation_size())});
    s += Row({"largest corrective rotation (degrees)", Fixed(rot_max, 3)});
    s += Row({"head albedo", StrCat(rgb(p.HeadAlbedo()), " (", Text(At(doc, "/provenance/head_albedo")), ")")});
    s += Row({"lights with gains", StrCat(p.num_lights())});
    return s + "</table>\n";
}

// The absorption kept and every candidate's score (bundles before the resolution selection
// have no resolutions).
std::string AbsorptionRow(const json& a) {
    auto size = [](const json& v) { return v.is_array() && v.size() == 3 ? StrCat(v[0], "x", v[1], "x", v[2]) : "?"; };
    const json& volume_kept = At(a, "/volume_kept");
    const bool volume = volume_kept.is_boolean() && volume_kept.get<bool>();
    const std::string kept = volume ? StrCat("volume ", size(At(a, "/volume_size"))) : "homogeneous";
    std::string why = "held-back lights:";
    if (!At(a, "/heldback_psnr_homogeneous_db").is_null())
        why += StrCat(" ", Fixed(Number(a, "/heldback_psnr_homogeneous_db"), 3), " dB homogeneous,");
    const json& resolutions = At(a, "/resolutions");
    if (resolutions.is_array())
        for (const json& r : resolutions)
            if (At(r, "/heldback_psnr_db").is_number())
                why += StrCat(" ", Fixed(Number(r, "/heldback_psnr_db"), 3), " dB volume ", size(At(r, "/size")), ",");
    if (!resolutions.is_array()) why += StrCat(" ", Fixed(Number(a, "/heldback_psnr_volume_db"), 3), " dB volume,");
    why += StrCat(" a step up needs +", Fixed(Number(a, "/tolerance_db"), 3), " dB");
    return Row({"absorption", kept, why});
}

std::string ChoiceTable(const json& doc) {
    std::string s = "<h3>The model chosen, and why</h3>\n<table><tr><th>choice</th><th>outcome</th><th>why</th></tr>\n";
    const json& bounces = At(doc, "/model/bounce_selection");
    std::string why = "fixed by FIT.json";
    if (!bounces.is_null()) {
        why = StrCat("light missing against ", bounces["reference_bounces"].dump(), " bounces, per candidate ",
                     bounces["candidates"].dump(), ": ");
        for (double m : Numbers(bounces["missing_light_fraction"])) why += Fixed(100 * m, 2) + " % ";
        why += StrCat("(tolerance ", Fixed(100 * Number(bounces, "/tolerance"), 2), " %): the fewest within it");
    }
    s += Row({"bounces", At(doc, "/model/bounces").dump(), why});
    const json& absorption = At(doc, "/absorption");
    if (!absorption.is_null()) s += AbsorptionRow(absorption);
    const json& corr = At(doc, "/correctives");
    if (!corr.is_null())
        s += Row({"rotation correctives", corr["kept"].get<bool>() ? "kept" : "dropped",
                  StrCat("held-back lights: ", Fixed(Number(corr, "/heldback_psnr_with_db"), 3), " dB with, ",
                         Fixed(Number(corr, "/heldback_psnr_without_db"), 3), " dB without (need +",
                         Fixed(Number(corr, "/tolerance_db"), 3), " dB), ", corr["frames"].dump(), " frames")});
    const json& res = At(doc, "/residual");
    if (res.is_null()) s += Row({"residual", "none", "stage 2 has not run"});
    else if (res.contains("reason")) s += Row({"residual", "dropped", EscapeHtml(res["reason"].get<std::string>())});
    else
        s += Row({"residual",
                  StrCat("view degree ", res["view_degree"].dump(), ", light degree ", res["light_degree"].dump(), ", ",
                         res["anchors"].dump(), " anchors, strand fraction ", res["strand_fraction"].dump(), ", ridge ",
                         Fixed(Number(res, "/ridge"), 6), "; ", res["coefficients"].dump(), " coefficients"),
                  "the smallest candidate within the tolerance of the best on the held-back frames (table below)"});
    return s + "</table>\n";
}

std::string CandidateTable(const json& doc) {
    const json& sel = At(doc, "/residual/selection");
    if (!sel.is_array() || sel.empty()) return "";
    std::string s =
        "<h3>Residual candidates</h3>\n<table><tr><th>view deg</th><th>light deg</th><th>anchors</th>"
        "<th>strand fraction</th><th>ridge</th><th>coefficients</th><th>held-back PSNR dB</th>"
        "<th>gain dB</th></tr>\n";
    for (const json& c : sel)
        s += Row({c["view_degree"].dump(), c["light_degree"].dump(), c["anchors"].dump(), c["strand_fraction"].dump(),
                  Fixed(Number(c, "/ridge"), 6), c["coefficients"].dump(), Fixed(Number(c, "/validation_psnr_db"), 3),
                  Fixed(Number(c, "/validation_gain_db"), 3)});
    return s + "</table>\n";
}

std::string CostSection(const json& doc, const EvalReport& r) {
    const double s1 = Number(doc, "/metrics/stage1_seconds"), s2 = Number(doc, "/residual/metrics/seconds");
    std::string s = "<h2>Cost</h2>\n<table><tr><th>what</th><th>value</th></tr>\n";
    s += Row({"stage 1 (s)", Fixed(s1, 1)});
    s += Row({"stage 2 (s)", Fixed(s2, 1)});
    s += Row({"this report's scoring (s)", Fixed(r.seconds, 1)});
    s += Row({"stage 1 peak memory (MiB)", Fixed(Number(doc, "/metrics/stage1_peak_rss_mib"), 0)});
    s += Row({"stage 2 peak memory (MiB)", Fixed(Number(doc, "/metrics/stage2_peak_rss_mib"), 0)});
    s += "</table>\n";
    // Speed against accuracy: what each stage's time bought in held-out quality.
    ChartSpec c{"speed and accuracy of this fit", "fit time (s)", "held-out linear PSNR dB"};
    const double p1 = Number(doc, "/metrics/stage1_heldout_psnr_db");
    c.series.push_back({"stage 1 alone (eval --no-residual at the fit's end)", "#1f77b4", {s1}, {p1}, true});
    if (r.residual && std::isfinite(s2))
        c.series.push_back({StrCat("this bundle (as scored above, ", r.spp, " spp)"),
                            "#d62728",
                            {s1 + s2},
                            {r.all.linear_psnr_db},
                            true});
    else
        c.series.push_back(
            {StrCat("this bundle (as scored above, ", r.spp, " spp)"), "#d62728", {s1}, {r.all.linear_psnr_db}, true});
    return s + ChartSvg(c) + "\n";
}

std::string Page(const fs::path& capture_dir, const fs::path& bundle_dir, const bundle::AssetBundle& b,
                 const EvalReport& r, const std::vector<SheetRow>& sheet, size_t scored, const ReportOptions& o) {
    json doc = json::parse(b.document_json);
    if (b.residual) doc["residual"] = json::parse(b.residual->section_json);  // kept apart by the bundle
    std::string s =
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>GroomLight fit report</title>\n"
        "<style>body{font-family:sans-serif;margin:24px;max-width:1200px}table{border-collapse:collapse;margin:8px "
        "0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#eee}"
        ".sheet img{width:192px;image-rendering:pixelated}svg{margin:4px;border:1px solid #eee}</style></head>"
        "<body>\n<h1>GroomLight fit report</h1>\n";
    s += StrCat("<p>Bundle <code>", EscapeHtml(bundle_dir.string()), "</code> on capture <code>",
                EscapeHtml(capture_dir.string()), "</code>; fitted by ", Text(At(doc, "/provenance/software")),
                ", seed ", At(doc, "/provenance/seed").dump(), ", ", At(doc, "/provenance/iterations").dump(),
                " stage-1 iterations.</p>\n");
    s += QualitySection(r) + SheetSection(sheet, scored, o.error_gain) + CurvesSection(doc);
    s += "<h2>Model</h2>\n" + ParameterTable(b, doc) + ChoiceTable(doc) + CandidateTable(doc);
    s += CostSection(doc, r) + FramesSection(r);
    return s + "</body></html>\n";
}

// The contact sheet's images, written as they are scored; the page inlines them afterwards.
FrameImagesSink SheetSink(const std::vector<size_t>& chosen, const fs::path& dir, double gain,
                          std::vector<SheetRow>& rows, Status& error) {
    return [&chosen, dir, gain, &rows, &error](const FrameEval& f, const FrameImages& im) {
        if (!error.ok() || std::find(chosen.begin(), chosen.end(), f.frame) == chosen.end()) return;
        SheetRow row{f, StrCat("images/frame_", f.frame, "_capture.png"),
                     StrCat("images/frame_", f.frame, "_prediction.png"),
                     StrCat("images/frame_", f.frame, "_error.png")};
        error = capture::WritePng(dir / row.capture_png, capture::ColourChannels(im.observed));
        if (error.ok()) error = capture::WritePng(dir / row.prediction_png, capture::ColourChannels(im.prediction));
        if (error.ok()) error = capture::WritePng(dir / row.error_png, ErrorMap(im, gain), true);
        rows.push_back(row);
    };
}

}  // namespace

StatusOr<ReportOutput> WriteFitReport(const fs::path& capture_dir, const fs::path& bundle_dir, const fs::path& out_dir,
                                      const ReportOptions& o) {
    GROOMLIGHT_ASSIGN_OR_RETURN(bundle::AssetBundle b, bundle::ReadBundle(bundle_dir));
    GROOMLIGHT_ASSIGN_OR_RETURN(capture::Capture cap, capture::LoadCapture(capture_dir));
    std::error_code ec;
    fs::create_directories(out_dir / "images", ec);
    if (ec) return absl::PermissionDeniedError(StrCat("'", out_dir.string(), "': ", ec.message()));
    const std::vector<size_t> scored = ScoredFrames(cap, o.eval);
    const std::vector<size_t> chosen = SheetFrames(scored, o.sheet_frames);
    std::vector<SheetRow> rows;
    Status written;
    GROOMLIGHT_ASSIGN_OR_RETURN(
        EvalReport r,
        EvaluateBundle(capture_dir, bundle_dir, o.eval, SheetSink(chosen, out_dir, o.error_gain, rows, written)));
    GROOMLIGHT_RETURN_IF_ERROR(written);
    ReportOutput out{std::move(r), out_dir / "report.html", {}};
    std::string page = Page(capture_dir, bundle_dir, b, out.eval, rows, scored.size(), o);
    // Inline the images: the page is one file that can be mailed or attached as it is.
    for (const SheetRow& row : rows)
        for (const std::string* png : {&row.capture_png, &row.prediction_png, &row.error_png}) {
            out.images.push_back(out_dir / *png);
            const std::string src = "src='" + *png + "'";
            const size_t at = page.find(src);
            if (at != std::string::npos) page.replace(at, src.size(), "src='" + DataUri(out_dir / *png) + "'");
        }
    GROOMLIGHT_RETURN_IF_ERROR(WriteFileBytesAtomically(out.html, page.data(), page.size()));
    return out;
}

}  // namespace groomlight::evaluation
