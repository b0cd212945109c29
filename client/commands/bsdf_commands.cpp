// groomlight bsdf eval | plot
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "client/commands/commands.h"
#include "core/base/strings.h"
#include "core/bsdf/chiang_hair.h"
#include "core/capture/image_io.h"

namespace groomlight::cli {
namespace {

struct EvalArgs {
    std::string csv, out;
    bool json = false;
};

struct PlotArgs {
    std::string out;
    double beta_m = 0.3, beta_n = 0.3, alpha = 2, eta = 1.55, theta_o = 30;
    std::vector<double> sigma_a;
    double eumelanin = 1.3, pheomelanin = 0;
    int width = 360;
    bool json = false;
};

int RunEval(const EvalArgs& args) {
    std::ifstream in(args.csv);
    if (!in) return ReportError(absl::NotFoundError(StrCat("csv '", args.csv, "': cannot open")));
    std::string line;
    if (!std::getline(in, line)) return ReportError(absl::InvalidArgumentError(StrCat("csv '", args.csv, "': empty")));
    std::map<std::string, size_t> column;
    size_t index = 0;
    for (std::string_view name : SplitAny(line, ",\r")) column[std::string(name)] = index++;
    const char* needed[] = {"h",         "eta",  "sa_r", "sa_g", "sa_b", "beta_m", "beta_n",
                            "alpha_deg", "wo_x", "wo_y", "wo_z", "wi_x", "wi_y",   "wi_z"};
    std::vector<size_t> at;
    for (const char* name : needed) {
        auto it = column.find(name);
        if (it == column.end())
            return ReportError(absl::InvalidArgumentError(StrCat("csv '", args.csv, "': missing column '", name, "'")));
        at.push_back(it->second);
    }
    std::ostringstream out;
    nlohmann::json rows = nlohmann::json::array();  // --json: the same values
    out << "f_r,f_g,f_b,pdf\n";
    out.precision(9);
    size_t row = 1;
    while (std::getline(in, line)) {
        ++row;
        if (line.empty() || line == "\r") continue;
        std::vector<std::string_view> cells = SplitAny(line, ",\r");
        std::vector<float> v;
        for (size_t c : at) {
            if (c >= cells.size())
                return ReportError(
                    absl::InvalidArgumentError(StrCat("csv '", args.csv, "': line ", row, ": too few columns")));
            std::string cell(cells[c]);
            char* end = nullptr;
            float x = std::strtof(cell.c_str(), &end);  // float32, as the reference was written
            if (end == cell.c_str() || !std::isfinite(x))
                return ReportError(absl::InvalidArgumentError(
                    StrCat("csv '", args.csv, "': line ", row, ": '", cell, "' is not a finite number")));
            v.push_back(x);
        }
        bsdf::ChiangHair<double> hair(v[0], v[1], {v[2], v[3], v[4]}, v[5], v[6], v[7]);
        Vec3d wo(v[8], v[9], v[10]), wi(v[11], v[12], v[13]);
        bsdf::Rgb<double> f = hair.Eval(wo, wi);
        out << f.x << "," << f.y << "," << f.z << "," << hair.Pdf(wo, wi) << "\n";
        rows.push_back({{"f", {f.x, f.y, f.z}}, {"pdf", hair.Pdf(wo, wi)}});
    }
    if (args.json && args.out.empty()) {
        PrintJsonLine({{"rows", rows}});
    } else if (args.out.empty()) {
        std::cout << out.str();
    } else {
        std::ofstream file(args.out);
        file << out.str();
        if (!file) return ReportError(absl::DataLossError(StrCat("'", args.out, "': write failed")));
        if (args.json) PrintJsonLine({{"wrote", args.out}, {"rows", rows.size()}});
    }
    return 0;
}

// Lat-long picture of F(wo, wi) = f |cos| averaged over h, for wo at theta_o in the normal plane
// (phi_o = 0): columns are phi_i in [-pi, pi), rows theta_i from +90 (toward the tip) to -90.
int RunPlot(const PlotArgs& args) {
    bsdf::Rgb<double> sigma_a = bsdf::SigmaAFromConcentration(args.eumelanin, args.pheomelanin);
    if (!args.sigma_a.empty()) {
        if (args.sigma_a.size() != 3) return ReportError(absl::InvalidArgumentError("--sigma-a takes 3 values"));
        sigma_a = {args.sigma_a[0], args.sigma_a[1], args.sigma_a[2]};
    }
    int w = args.width, h = w / 2;
    capture::Image image(w, h, 3);
    double to = args.theta_o * bsdf::kPi / 180;
    Vec3d wo(std::sin(to), std::cos(to), 0);
    const int kH = 32;
    double peak = 0;
    for (int y = 0; y < h; ++y) {
        double ti = bsdf::kPi * (0.5 - (y + 0.5) / h);
        for (int x = 0; x < w; ++x) {
            double pi = 2 * bsdf::kPi * ((x + 0.5) / w - 0.5);
            Vec3d wi(std::sin(ti), std::cos(ti) * std::cos(pi), std::cos(ti) * std::sin(pi));
            bsdf::Rgb<double> sum;
            for (int k = 0; k < kH; ++k) {
                bsdf::ChiangHair<double> hair(-1 + 2 * (k + 0.5) / kH, args.eta, sigma_a, args.beta_m, args.beta_n,
                                              args.alpha);
                sum += hair.EvalProjected(wo, wi);
            }
            sum = sum / double(kH);
            for (size_t c = 0; c < 3; ++c) {
                image.at(x, y, int(c)) = float(sum[c]);
                peak = std::max(peak, sum[c]);
            }
        }
    }
    // Scale so that the brightest lobe is white; display with a mild log to show the weak lobes.
    for (float& v : image.pixels) v = float(std::log1p(16 * v / peak) / std::log1p(16.0));
    Status s = capture::WritePng(args.out, image);
    if (!s.ok()) return ReportError(s);
    if (args.json) {
        PrintJsonLine({{"wrote", args.out}, {"width", w}, {"height", h}, {"peak", peak}});
        return 0;
    }
    std::cout << "wrote " << args.out << " (" << w << "x" << h << ", peak F " << peak
              << "; x: phi_i from -180 to 180 deg, y: theta_i from +90 (tip) to -90)\n";
    return 0;
}

}  // namespace

void AddBsdfCommands(CLI::App& app, Runner& run) {
    CLI::App* bsdf = app.add_subcommand("bsdf", "Evaluate and plot the Chiang hair BSDF");
    bsdf->require_subcommand(1);
    auto eval = std::make_shared<EvalArgs>();
    CLI::App* e = bsdf->add_subcommand("eval",
                                       "Evaluate f and pdf for rows of a CSV with pbrt-v3 golden "
                                       "columns (h, eta, sa_r..., alpha in degrees; extra columns ignored). "
                                       "f includes 1/|cos theta_i| like pbrt's HairBSDF::f");
    e->add_option("--csv", eval->csv, "Input CSV")->required();
    e->add_option("--out", eval->out, "Output CSV (header f_r,f_g,f_b,pdf); default stdout");
    e->add_flag("--json", eval->json,
                "Print the rows as one JSON line ({\"rows\": [{f, pdf}]}), or with --out what was written");
    e->callback([eval, &run] { run = [eval] { return RunEval(*eval); }; });

    auto plot = std::make_shared<PlotArgs>();
    CLI::App* p = bsdf->add_subcommand("plot", "Write a PNG of the lobes F(wo, wi) averaged over h");
    p->add_option("--out", plot->out, "Output PNG")->required();
    p->add_option("--beta-m", plot->beta_m, "Longitudinal roughness")->capture_default_str();
    p->add_option("--beta-n", plot->beta_n, "Azimuthal roughness")->capture_default_str();
    p->add_option("--alpha", plot->alpha, "Cuticle tilt, degrees")->capture_default_str();
    p->add_option("--eta", plot->eta, "Index of refraction")->capture_default_str();
    p->add_option("--eumelanin", plot->eumelanin, "Eumelanin concentration")->capture_default_str();
    p->add_option("--pheomelanin", plot->pheomelanin, "Pheomelanin concentration")->capture_default_str();
    p->add_option("--sigma-a", plot->sigma_a, "Absorption RGB per unit radius (overrides melanin)")->expected(3);
    p->add_option("--theta-o", plot->theta_o, "Viewing angle from the normal plane, degrees")->capture_default_str();
    p->add_option("--width", plot->width, "Image width (height = width / 2)")->check(CLI::Range(16, 4096));
    p->add_flag("--json", plot->json, "Print one JSON line (the file, its size, the peak) instead of text");
    p->callback([plot, &run] { run = [plot] { return RunPlot(*plot); }; });
}

}  // namespace groomlight::cli
