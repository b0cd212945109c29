// The hair BSDF against pbrt-v3: its golden values, its own tests (hair_bsdf.md section 8) and
// derivatives against finite differences.
#include "core/bsdf/chiang_hair.h"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "core/base/rng.h"
#include "core/bsdf/hair_frame.h"

namespace groomlight::bsdf {
namespace {

using Vec3 = groomlight::Vec3d;

Vec3 UniformSphere(double u0, double u1) {
    double z = 1 - 2 * u0, r = std::sqrt(std::max(0.0, 1 - z * z)), phi = 2 * kPi * u1;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

struct GoldenRow {
    std::vector<float> v;
};

std::vector<std::vector<float>> ReadGolden(std::vector<std::string>& header) {
    std::string path = std::string(GROOMLIGHT_SHARED_DATA) + "/../reference/pbrt_v3_hair_golden.csv";
    std::ifstream in(path);
    EXPECT_TRUE(in.good()) << path;
    std::string line;
    std::getline(in, line);
    std::stringstream hs(line);
    for (std::string col; std::getline(hs, col, ',');) header.push_back(col);
    std::vector<std::vector<float>> rows;
    while (std::getline(in, line)) {
        if (line.empty()) continue;
        std::vector<float> row;
        std::stringstream ss(line);
        // Parse as float32 (strtof): the demuxed sample bits depend on it.
        for (std::string cell; std::getline(ss, cell, ',');) row.push_back(std::strtof(cell.c_str(), nullptr));
        rows.push_back(row);
    }
    return rows;
}

double RelErr(double a, double ref) { return std::abs(a - ref) / std::max(std::abs(ref), 1e-30); }

TEST(ChiangHair, MatchesPbrtV3GoldenValues) {
    std::vector<std::string> header;
    auto rows = ReadGolden(header);
    ASSERT_GE(rows.size(), 100u);
    auto col = [&](const char* name) {
        auto it = std::find(header.begin(), header.end(), name);
        EXPECT_NE(it, header.end()) << name;
        return size_t(it - header.begin());
    };
    size_t h = col("h"), eta = col("eta"), sa = col("sa_r"), bm = col("beta_m"), bn = col("beta_n"),
           al = col("alpha_deg"), wo = col("wo_x"), wi = col("wi_x"), f = col("f_r"), pdf = col("pdf"), u0 = col("u0"),
           u1 = col("u1"), swi = col("swi_x"), sf = col("sf_r"), spdf = col("spdf");
    double max_f = 0, max_pdf = 0, max_swi = 0, max_sf = 0, max_spdf = 0;
    for (size_t i = 0; i < rows.size(); ++i) {
        const auto& r = rows[i];
        ChiangHair<double> bsdf(r[h], r[eta], {r[sa], r[sa + 1], r[sa + 2]}, r[bm], r[bn], r[al]);
        Vec3 o(r[wo], r[wo + 1], r[wo + 2]), in(r[wi], r[wi + 1], r[wi + 2]);
        Rgb<double> value = bsdf.Eval(o, in);
        for (size_t c = 0; c < 3; ++c) {
            double ref = r[f + c];
            double err = std::abs(value[c] - ref) <= 1e-6 ? 0 : RelErr(value[c], ref);
            max_f = std::max(max_f, err);
            EXPECT_LT(err, 1e-3) << "row " << i << " channel " << c << ": " << value[c] << " vs " << ref;
        }
        double p = bsdf.Pdf(o, in);
        double p_joint = 0;
        Rgb<double> F_joint = bsdf.EvalProjectedWithPdf(o, in, p_joint);
        EXPECT_EQ(p_joint, p) << "row " << i;
        EXPECT_EQ(F_joint, bsdf.EvalProjected(o, in)) << "row " << i;
        double perr = std::abs(p - r[pdf]) <= 1e-6 ? 0 : RelErr(p, r[pdf]);
        max_pdf = std::max(max_pdf, perr);
        EXPECT_LT(perr, 1e-3) << "row " << i << ": pdf " << p << " vs " << r[pdf];
        HairSample<double> s = bsdf.SamplePbrtV3(o, r[u0], r[u1]);
        for (size_t c = 0; c < 3; ++c) {
            max_swi = std::max(max_swi, std::abs(s.wi[c] - r[swi + c]));
            double ref = r[sf + c];
            max_sf = std::max(max_sf, std::abs(s.f[c] - ref) <= 1e-6 ? 0 : RelErr(s.f[c], ref));
        }
        max_spdf = std::max(max_spdf, RelErr(s.pdf, r[spdf]));
    }
    std::cout << "golden rows " << rows.size() << ": max rel err f " << max_f << ", pdf " << max_pdf
              << ", sampled wi abs " << max_swi << ", sampled f " << max_sf << ", sampled pdf " << max_spdf << "\n";
    EXPECT_LT(max_swi, 1e-4);
    EXPECT_LT(max_sf, 1e-3);
    EXPECT_LT(max_spdf, 1e-3);
}

TEST(ChiangHair, SigmaAConversionsMatchPbrt) {
    Rgb<double> a = SigmaAFromConcentration(1.3, 0.0);
    EXPECT_NEAR(a.x, 0.544699967, 1e-7);
    EXPECT_NEAR(a.y, 0.906099975, 1e-7);
    EXPECT_NEAR(a.z, 1.7809999, 1e-6);
    Rgb<double> b = SigmaAFromConcentration(0.3, 0.2);
    EXPECT_NEAR(b.z, 0.620999992, 1e-7);
    Rgb<double> r = SigmaAFromReflectance(Rgb<double>(0.2, 0.5, 0.8), 0.3);
    EXPECT_NEAR(r.x, 0.0747053474, 1e-6);
    EXPECT_NEAR(r.y, 0.0138565181, 1e-7);
    EXPECT_NEAR(r.z, 0.00143605738, 1e-8);
    Rgb<double> r9 = SigmaAFromReflectance(Rgb<double>(0.2, 0.5, 0.8), 0.9);
    EXPECT_NEAR(r9.x, 0.178815797, 1e-6);
}

// pbrt-v3 Hair.WhiteFurnace: sigma_a = 0, uniform wi, 300k samples per cell.
TEST(ChiangHair, WhiteFurnaceUniform) {
    Pcg32 rng(1);
    Vec3 wo = UniformSphere(rng.NextDouble(), rng.NextDouble());
    for (double beta_m = 0.1; beta_m < 1; beta_m += 0.2) {
        for (double beta_n = 0.1; beta_n < 1; beta_n += 0.2) {
            const int n = 300000;
            double sum = 0;
            for (int i = 0; i < n; ++i) {
                double h = -1 + 2 * rng.NextDouble();
                ChiangHair<double> bsdf(h, 1.55, {0, 0, 0}, beta_m, beta_n, 0);
                Vec3 wi = UniformSphere(rng.NextDouble(), rng.NextDouble());
                sum += Luminance(bsdf.EvalProjected(wo, wi));
            }
            double avg = sum / (n / (4 * kPi));
            EXPECT_GE(avg, 0.95) << beta_m << " " << beta_n;
            EXPECT_LE(avg, 1.05) << beta_m << " " << beta_n;
        }
    }
}

// pbrt-v3 Hair.WhiteFurnaceSampled: importance sampled, within 1%.
TEST(ChiangHair, WhiteFurnaceSampled) {
    Pcg32 rng(2);
    Vec3 wo = UniformSphere(rng.NextDouble(), rng.NextDouble());
    for (double beta_m = 0.1; beta_m < 1; beta_m += 0.2) {
        for (double beta_n = 0.1; beta_n < 1; beta_n += 0.2) {
            const int n = 100000;
            double sum = 0;
            for (int i = 0; i < n; ++i) {
                double h = -1 + 2 * rng.NextDouble();
                ChiangHair<double> bsdf(h, 1.55, {0, 0, 0}, beta_m, beta_n, 0);
                auto s = bsdf.Sample(wo, rng.NextDouble(), rng.NextDouble(), rng.NextDouble(), rng.NextDouble());
                if (s.pdf > 0) sum += Luminance(s.f) * std::abs(s.wi.z) / s.pdf;
            }
            EXPECT_NEAR(sum / n, 1.0, 0.01) << beta_m << " " << beta_n;
        }
    }
}

// pbrt-v3 Hair.SamplingWeights: with sigma_a = 0 every weight f |cos| / pdf is 1.
TEST(ChiangHair, SamplingWeightsAreOne) {
    Pcg32 rng(3);
    double worst = 0;
    for (double beta_m = 0.1; beta_m < 1; beta_m += 0.2) {
        for (double beta_n = 0.4; beta_n < 1; beta_n += 0.2) {
            for (int i = 0; i < 10000; ++i) {
                double h = -1 + 2 * rng.NextDouble();
                ChiangHair<double> bsdf(h, 1.55, {0, 0, 0}, beta_m, beta_n, 0);
                Vec3 wo = UniformSphere(rng.NextDouble(), rng.NextDouble());
                auto s = bsdf.Sample(wo, rng.NextDouble(), rng.NextDouble(), rng.NextDouble(), rng.NextDouble());
                if (s.pdf > 0) {
                    double w = Luminance(s.f) * std::abs(s.wi.z) / s.pdf;
                    worst = std::max(worst, std::abs(w - 1));
                }
            }
        }
    }
    EXPECT_LT(worst, 1e-3);
}

// pbrt-v3 Hair.SamplingConsistency: importance and uniform estimates of the same integral agree.
TEST(ChiangHair, SamplingConsistency) {
    Pcg32 rng(4);
    for (double beta_m = 0.2; beta_m < 1; beta_m += 0.2) {
        for (double beta_n = 0.4; beta_n < 1; beta_n += 0.2) {
            Vec3 wo = UniformSphere(rng.NextDouble(), rng.NextDouble());
            const int n = 65536;
            double importance = 0, uniform = 0;
            for (int i = 0; i < n; ++i) {
                double h = -1 + 2 * rng.NextDouble();
                ChiangHair<double> bsdf(h, 1.55, {0.25, 0.25, 0.25}, beta_m, beta_n, 0);
                double u0 = rng.NextDouble(), u1 = rng.NextDouble(), u2 = rng.NextDouble(), u3 = rng.NextDouble();
                auto s = bsdf.Sample(wo, u0, u1, u2, u3);
                if (s.pdf > 0) importance += Luminance(s.f) * s.wi.z * s.wi.z * std::abs(s.wi.z) / s.pdf;
                Vec3 wi = UniformSphere(u2, u3);
                uniform += Luminance(bsdf.EvalProjected(wo, wi)) * wi.z * wi.z;
            }
            importance /= n;
            uniform /= n / (4 * kPi);
            EXPECT_LT(std::abs(importance - uniform) / uniform, 0.05) << beta_m << " " << beta_n;
        }
    }
}

// pbrt-v4 Hair.HOnTheEdge plus a sweep of the whole domain: never NaN or Inf.
TEST(ChiangHair, FiniteEverywhereIncludingEdges) {
    ChiangHair<double> edge(-1, 1.55, {0, 0, 0}, 0.1, 0.1, 0);
    Vec3 wo(0.54986966, 0.03359017, 0.83457476), wi(-0.37383357, -0.91920084, 0.12376696);
    Rgb<double> f = edge.Eval(wo, wi);
    EXPECT_TRUE(IsFinite(f));
    EXPECT_TRUE(std::isfinite(edge.Pdf(wo, wi)));
    Pcg32 rng(5);
    const double hs[] = {-1, -0.999999, 0, 0.999999, 1};
    const double betas[] = {0.0, 0.01, 0.3, 1.0, 1.5};
    const double etas[] = {0.8, 1.0, 1.0001, 1.33, 1.55};
    const double alphas[] = {0, 2, 10, -5};
    const Vec3 special[] = {{1, 0, 0}, {-1, 0, 0}, {0, 0, 1}, {0, 1, 0}, {0.9999999, 0, 0.0004472}};
    size_t bad = 0, total = 0;
    for (double h : hs)
        for (double b : betas)
            for (double eta : etas)
                for (double a : alphas) {
                    for (double sa : {0.0, 0.5, 100.0}) {
                        ChiangHair<double> bsdf(h, eta, {sa, sa, sa}, b, 1.0 - b * 0.5, a);
                        for (int k = 0; k < 12; ++k) {
                            Vec3 o = k < 5 ? special[k] : UniformSphere(rng.NextDouble(), rng.NextDouble());
                            Vec3 i =
                                k % 3 == 0 ? special[(k + 1) % 5] : UniformSphere(rng.NextDouble(), rng.NextDouble());
                            Rgb<double> v = bsdf.Eval(o, i);
                            double p = bsdf.Pdf(o, i);
                            auto s =
                                bsdf.Sample(o, rng.NextDouble(), rng.NextDouble(), rng.NextDouble(), rng.NextDouble());
                            total++;
                            bad += !IsFinite(v) || !std::isfinite(p) || !IsFinite(s.wi) || !IsFinite(s.f) ||
                                !std::isfinite(s.pdf);
                        }
                    }
                }
    EXPECT_EQ(bad, 0u) << "of " << total;
}

// Dual-number derivatives against central finite differences, for every parameter.
TEST(ChiangHair, DualDerivativesMatchFiniteDifferences) {
    using D = Dual<10>;
    // 0-2 sigma_a, 3 beta_m, 4 beta_n, 5 alpha, 6 eta, 7-9 frame rotation.
    auto eval = [](const std::array<double, 10>& p, const Vec3& wo_world, const Vec3& wi_world, double h) {
        std::array<D, 10> x;
        for (int i = 0; i < 10; ++i) x[size_t(i)] = D::Variable(p[size_t(i)], i);
        HairFrame<D> base{{D(1), D(0), D(0)}, {D(0), D(1), D(0)}, {D(0), D(0), D(1)}};
        HairFrame<D> frame = base.Rotated({x[7], x[8], x[9]});
        groomlight::Vec3<D> wo(D(wo_world.x), D(wo_world.y), D(wo_world.z)),
            wi(D(wi_world.x), D(wi_world.y), D(wi_world.z));
        ChiangHair<D> bsdf(D(h), x[6], {x[0], x[1], x[2]}, x[3], x[4], x[5]);
        return bsdf.EvalProjected(frame.ToLocal(wo), frame.ToLocal(wi));
    };
    Pcg32 rng(6);
    double worst = 0;
    int checked = 0;
    for (int trial = 0; trial < 40; ++trial) {
        std::array<double, 10> p = {
            0.2 + rng.NextDouble(),         0.1 + rng.NextDouble(),
            0.5 * rng.NextDouble(),         0.2 + 0.6 * rng.NextDouble(),
            0.2 + 0.6 * rng.NextDouble(),   -3 + 8 * rng.NextDouble(),
            1.3 + 0.4 * rng.NextDouble(),   0.1 * (rng.NextDouble() - 0.5),
            0.1 * (rng.NextDouble() - 0.5), trial % 4 == 0 ? 0.0 : 0.1 * (rng.NextDouble() - 0.5)};
        if (trial % 4 == 0) p[7] = p[8] = 0;  // the identity rotation, where stage 1 starts
        Vec3 wo = UniformSphere(rng.NextDouble(), rng.NextDouble());
        Vec3 wi = UniformSphere(rng.NextDouble(), rng.NextDouble());
        double h = -0.9 + 1.8 * rng.NextDouble();
        Rgb<D> value = eval(p, wo, wi, h);
        for (int k = 0; k < 10; ++k) {
            const double eps = 1e-6;
            auto plus = p, minus = p;
            plus[size_t(k)] += eps;
            minus[size_t(k)] -= eps;
            Rgb<D> fp = eval(plus, wo, wi, h), fm = eval(minus, wo, wi, h);
            for (size_t c = 0; c < 3; ++c) {
                double fd = (fp[c].v - fm[c].v) / (2 * eps);
                double ad = value[c].d[size_t(k)];
                double scale = std::max(std::abs(fd), 2e-2 * std::max(1e-3, std::abs(value[c].v)));
                double err = std::abs(ad - fd) / scale;
                worst = std::max(worst, err);
                ++checked;
                EXPECT_LT(err, 2e-3) << "trial " << trial << " param " << k << " channel " << c << ": dual " << ad
                                     << " fd " << fd;
            }
        }
    }
    std::cout << "dual vs FD: " << checked << " derivatives, worst relative error " << worst << "\n";
}

TEST(HairFrame, RodriguesRotationIsRigidAndMatchesAxisAngle) {
    Vec3 r(0.3, -0.2, 0.5);
    Vec3 v(0.1, 0.7, -0.4);
    Vec3 w = RotateRodrigues(r, v);
    EXPECT_NEAR(Length(w), Length(v), 1e-12);
    // Rotation by pi/2 about z maps x to y.
    Vec3 y = RotateRodrigues(Vec3(0, 0, kPi / 2), Vec3(1, 0, 0));
    EXPECT_NEAR(y.x, 0, 1e-12);
    EXPECT_NEAR(y.y, 1, 1e-12);
    // Tiny rotations go through the series branch and agree with the closed form.
    Vec3 small(1e-5, 2e-5, -1e-5);
    Vec3 s = RotateRodrigues(small, v);
    Vec3 expect = v + Cross(small, v);
    EXPECT_NEAR(s.x, expect.x, 1e-9);
}

}  // namespace
}  // namespace groomlight::bsdf
