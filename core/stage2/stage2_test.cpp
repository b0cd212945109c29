#include <cmath>

#include <gtest/gtest.h>

#include "core/base/binary_reader.h"
#include "core/base/rng.h"
#include "core/geometry/strand_io.h"
#include "core/render/environment.h"
#include "core/splat/rasterizer.h"
#include "core/stage2/residual_model.h"
#include "core/stage2/residual_operator.h"
#include "core/stage2/residual_render.h"
#include "core/stage2/solvers.h"
#include "core/stage2/stage2_fit.h"

namespace groomlight::stage2 {
namespace {

namespace fs = std::filesystem;

geometry::StrandSet SintelLite() {
    auto s = geometry::ReadStrands(std::string(GROOMLIGHT_SHARED_DATA) + "/sintel_lite/sintel_lite_hair.tfx");
    EXPECT_TRUE(s.ok()) << s.status();
    s->scale_to_meters = 0.01;
    geometry::ConvertToMeters(*s);
    return *s;
}

Vec3d Centre(const geometry::StrandSet& s) {
    Vec3d sum;
    for (const Vec3f& p : s.points) sum += Vec3d(p);
    return sum / double(s.points.size());
}

// A small rig around the sintel_lite groom: three cameras, four lights, every covered pixel a row.
struct Rig {
    geometry::StrandSet strands = SintelLite();
    splat::StrandGaussians gaussians;
    std::vector<SplatCamera> cameras;
    std::vector<ResidualFrame> frames;
    ResidualConfig config;

    explicit Rig(ResidualConfig c) : config(c) {
        gaussians = splat::BuildStrandGaussians(strands, 3e-4, config.gaussian_options());
        Vec3d centre = Centre(strands);
        std::vector<capture::Camera> cams;
        for (int i = 0; i < 3; ++i) {
            double a = 0.8 * i;
            cams.push_back(capture::Camera::LookAt("c" + std::to_string(i), 40, 40,
                                                   centre + Vec3d(0.6 * std::sin(a), 0.1, 0.6 * std::cos(a)), centre,
                                                   {0, 1, 0}, 35));
        }
        cameras = BuildSplatCameras(gaussians, cams);
        for (size_t v = 0; v < cameras.size(); ++v) {
            for (int l = 0; l < 4; ++l) {
                ResidualFrame f;
                f.camera = v;
                f.light = {"l", centre + Vec3d(std::cos(1.7 * l), 0.5, std::sin(1.7 * l)) * 1.5,
                           Vec3d(9, 8, 7) * (1 + 0.1 * l)};
                f.exposure = 0.8 + 0.1 * double(v);
                const auto& w = cameras[v].weights;
                for (uint32_t p = 0; p + 1 < w.pixel_begin.size(); ++p)
                    if (w.pixel_begin[p + 1] > w.pixel_begin[p]) f.pixels.push_back(p);
                frames.push_back(f);
            }
        }
    }
};

Vector Random(size_t n, uint64_t seed) {
    Pcg32 rng(seed, 3);
    Vector v(n);
    for (double& x : v) x = rng.NextDouble() * 2 - 1;
    return v;
}

TEST(ResidualOperator, AdjointMatchesForward) {
    ResidualConfig c;
    c.view_degree = 2;
    c.light_degree = 3;
    c.anchors = 4;
    c.strand_fraction = 0.5;
    c.segments = 5;
    Rig rig(c);
    ResidualOperator A(c, rig.gaussians, rig.cameras, rig.frames);
    ASSERT_GT(A.rows(), 1000u);
    Vector x = Random(A.cols(), 1), y = Random(A.rows(), 2), Ax, Aty;
    A.Apply(x, Ax);
    A.ApplyAdjoint(y, Aty);
    double lhs = 0, rhs = 0, scale = 0;
    for (size_t i = 0; i < y.size(); ++i) {
        lhs += Ax[i] * y[i];
        scale += std::abs(Ax[i] * y[i]);
    }
    for (size_t i = 0; i < x.size(); ++i) rhs += x[i] * Aty[i];
    EXPECT_NEAR(lhs, rhs, 1e-6 * scale);  // float colours in A: relative to the sum of magnitudes
    EXPECT_GT(scale, 0);
    // The Jacobi diagonal is positive exactly where A^T A has mass, and bounds no column by zero.
    Vector d = A.ApproxDiagonal();
    size_t seen = 0;
    for (size_t q = 0; q < d.size(); ++q) {
        EXPECT_GE(d[q], 0);
        if (d[q] == 0) { EXPECT_EQ(Aty[q], 0) << q; }
        seen += d[q] > 0;
    }
    EXPECT_GT(seen, d.size() / 4);
    // The blocks hold that diagonal on theirs and are symmetric.
    Vector blocks = A.ApproxBlockDiagonal();
    const size_t b = A.block_size();
    ASSERT_EQ(blocks.size(), A.cols() * b);
    for (size_t q = 0; q < d.size(); ++q) EXPECT_NEAR(blocks[q * b + q % b], d[q], 1e-9 * (1 + d[q])) << q;
    double asym = 0, mass = 0;
    for (size_t k = 0; k < A.cols() / b; ++k)
        for (size_t i = 0; i < b; ++i)
            for (size_t j = 0; j < b; ++j) {
                asym = std::max(asym, std::abs(blocks[(k * b + i) * b + j] - blocks[(k * b + j) * b + i]));
                mass = std::max(mass, std::abs(blocks[(k * b + i) * b + j]));
            }
    EXPECT_LE(asym, 1e-12 * mass);
}

TEST(ResidualOperator, ForwardEqualsThePerGaussianRender) {
    // The operator's fused contraction against the plain evaluation used for rendering.
    ResidualConfig c;
    c.view_degree = 3;
    c.light_degree = 1;
    c.anchors = 2;
    c.segments = 4;
    Rig rig(c);
    ResidualOperator A(c, rig.gaussians, rig.cameras, rig.frames);
    ResidualModel model(c, rig.gaussians.num_strands());
    model.coeffs() = Random(model.coeffs().size(), 5);
    Vector Ax;
    A.Apply(model.coeffs(), Ax);
    for (size_t n = 0; n < rig.frames.size(); n += 5) {
        const ResidualFrame& f = rig.frames[n];
        ResidualLighting lighting;
        lighting.point_lights = {f.light};
        auto img = RenderResidual(model, rig.strands, 3e-4, rig.cameras[f.camera].camera, lighting);
        ASSERT_TRUE(img.ok()) << img.status();
        double max_abs = 0, max_err = 0;
        for (size_t k = 0; k < f.pixels.size(); ++k)
            for (size_t ch = 0; ch < 3; ++ch) {
                double want = f.exposure * img->pixels[3 * f.pixels[k] + ch], got = Ax[A.row_offset(n) + 3 * k + ch];
                max_abs = std::max(max_abs, std::abs(want));
                max_err = std::max(max_err, std::abs(want - got));
            }
        EXPECT_GT(max_abs, 0);
        EXPECT_LT(max_err, 1e-4 * max_abs) << "frame " << n;
    }
}

TEST(ResidualModel, EnvironmentContractionEqualsADirectionalLight) {
    // A distant light of irradiance E from direction w is the environment E delta(w): its light-SH
    // projection is E Y_k(w) in one cell, and the fibre's contraction must equal the point-light
    // response, fibre cosine included.
    ResidualConfig c;
    c.anchors = 3;
    ResidualModel model(c, 1);
    model.coeffs() = Random(model.coeffs().size(), 9);
    splat::Gaussian3D g;
    g.mean = {0.1f, 0.2f, 0.05f};
    g.axis = Vec3f(Normalize(Vec3d(0.2, -0.4, 0.9)));
    g.s = 0.3f;
    Vec3d w = Normalize(Vec3d(0.3, 0.8, -0.5));
    double d = 7.0;
    capture::PointLight light{"sun", Vec3d(g.mean) + w * d, Vec3d(2, 3, 4) * (d * d)};
    std::vector<splat::ShCell> cells(1);
    cells[0].direction = w;
    double y[16];
    splat::EvalSh(3, w, y);
    for (int k = 0; k < 16; ++k) cells[0].e[size_t(k)] = Vec3d(2, 3, 4) * y[k];
    Vec3d eye(0.5, 0.1, 1.2);
    Vec3d a = model.PointLightColor(g, eye, light),
          b = model.EnvironmentColor(g, eye, FibreEnvironmentSh(cells, g.axis));
    for (size_t ch = 0; ch < 3; ++ch) EXPECT_NEAR(a[ch], b[ch], 1e-6 * (1 + std::abs(a[ch])));
    EXPECT_GT(std::abs(a.x), 0);
}

TEST(ResidualModel, FibreEnvironmentProjectionMatchesDirectIntegration) {
    // integral of L(w) cos(theta_i) Y_k(w) dw on a fine grid against the coarse-cell sum.
    capture::Image img;
    img.width = 64;
    img.height = 32;
    img.channels = 3;
    img.pixels.resize(size_t(64 * 32 * 3));
    for (int v = 0; v < 32; ++v)
        for (int u = 0; u < 64; ++u)
            for (int ch = 0; ch < 3; ++ch)
                img.pixels[size_t((v * 64 + u) * 3 + ch)] =
                    float(1 + std::sin(0.2 * u + ch) * std::cos(0.3 * v)) + (u == 40 && v == 10 ? 50.f : 0.f);
    auto env = render::Environment::FromImage(img, 30);
    ASSERT_TRUE(env.ok()) << env.status();
    Vec3f axis(Normalize(Vec3d(0.3, 0.9, 0.2)));
    auto coarse = FibreEnvironmentSh(splat::ProjectEnvironmentCells(*env), axis);
    std::array<Vec3d, splat::kMaxShCount> fine{};
    const int H = 512, W = 1024;
    double y[16];
    for (int v = 0; v < H; ++v) {
        double d_omega = (2 * M_PI / W) * (std::cos(M_PI * v / H) - std::cos(M_PI * (v + 1) / H));
        for (int u = 0; u < W; ++u) {
            Vec3d dir(env->DirectionAt((u + 0.5f) / W, (v + 0.5f) / H));
            double along = Dot(dir, Vec3d(axis));
            splat::EvalSh(3, dir, y);
            Vec3d L(env->TexelRadiance(u * 64 / W, v * 32 / H));
            for (int k = 0; k < 16; ++k) fine[size_t(k)] += L * (y[k] * std::sqrt(1 - along * along) * d_omega);
        }
    }
    double scale = std::abs(fine[0].x);
    for (int k = 0; k < 16; ++k)
        for (size_t ch = 0; ch < 3; ++ch)
            EXPECT_NEAR(coarse[size_t(k)][ch], fine[size_t(k)][ch], 0.01 * scale) << "k " << k;
}

TEST(ResidualModel, AnchorsInterpolateLinearly) {
    AnchorPair p = AnchorsAt(8, 0.5f);
    EXPECT_EQ(p.a0, 3u);
    EXPECT_EQ(p.a1, 4u);
    EXPECT_NEAR(p.w1, 0.5f, 1e-6);
    p = AnchorsAt(8, 1.0f);
    EXPECT_EQ(p.a1, 7u);
    EXPECT_NEAR(p.w1, 1.0f, 1e-6);
    p = AnchorsAt(1, 0.7f);
    EXPECT_EQ(p.a0, 0u);
    EXPECT_EQ(p.w0, 1.0f);
    EXPECT_EQ(p.w1, 0.0f);
}

TEST(ResidualModel, FileRoundTrip) {
    ResidualConfig c;
    c.view_degree = 1;
    c.light_degree = 2;
    c.anchors = 4;
    c.strand_fraction = 0.25;
    ResidualModel m(c, 17);
    m.coeffs() = Random(m.coeffs().size(), 4);
    fs::path dir = fs::path(GROOMLIGHT_TEST_OUTPUT) / "stage2";
    fs::create_directories(dir);
    ASSERT_TRUE(WriteResidual(dir / "r.bin", m).ok());
    auto back = ReadResidual(dir / "r.bin");
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->num_strands(), 17u);
    EXPECT_EQ(back->config().light_degree, 2);
    EXPECT_EQ(back->config().strand_fraction, 0.25);
    for (size_t i = 0; i < m.coeffs().size(); ++i) EXPECT_EQ(back->coeffs()[i], double(float(m.coeffs()[i])));
    // A truncated file names what is missing.
    auto bytes = ReadFileBytes(dir / "r.bin");
    ASSERT_TRUE(WriteFileBytesAtomically(dir / "short.bin", bytes->data(), bytes->size() - 8).ok());
    auto bad = ReadResidual(dir / "short.bin");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(std::string(bad.status().message()).find("coefficients"), std::string::npos) << bad.status();
}

// Dense least squares with a ridge: (A^T A + R) x = A^T b by Gaussian elimination.
Vector NormalEquations(const std::vector<Vector>& A, const Vector& b, const Vector& ridge) {
    size_t n = ridge.size();
    std::vector<Vector> M(n, Vector(n + 1, 0.0));
    for (size_t i = 0; i < n; ++i) {
        for (size_t j = 0; j < n; ++j)
            for (size_t r = 0; r < A.size(); ++r) M[i][j] += A[r][i] * A[r][j];
        M[i][i] += ridge[i];
        for (size_t r = 0; r < A.size(); ++r) M[i][n] += A[r][i] * b[r];
    }
    for (size_t k = 0; k < n; ++k) {
        size_t piv = k;
        for (size_t i = k + 1; i < n; ++i)
            if (std::abs(M[i][k]) > std::abs(M[piv][k])) piv = i;
        std::swap(M[k], M[piv]);
        for (size_t i = k + 1; i < n; ++i) {
            double f = M[i][k] / M[k][k];
            for (size_t j = k; j <= n; ++j) M[i][j] -= f * M[k][j];
        }
    }
    Vector x(n);
    for (size_t k = n; k-- > 0;) {
        double s = M[k][n];
        for (size_t j = k + 1; j < n; ++j) s -= M[k][j] * x[j];
        x[k] = s / M[k][k];
    }
    return x;
}

TEST(Solvers, CglsReachesTheNormalEquationSolution) {
    const size_t rows = 60, cols = 12;
    Pcg32 rng(42, 1);
    std::vector<Vector> A(rows, Vector(cols));
    for (size_t r = 0; r < rows; ++r)
        for (size_t c = 0; c < cols; ++c) A[r][c] = (rng.NextDouble() - 0.5) * (1 + 5.0 * double(c));  // badly scaled
    Vector b = Random(rows, 7), ridge(cols);
    for (size_t c = 0; c < cols; ++c) ridge[c] = 0.05 * double(1 + c % 3);
    LeastSquaresProblem p;
    p.rows = rows;
    p.cols = cols;
    p.b = &b;
    p.ridge = ridge;
    p.apply = [&](const Vector& x, Vector& y) {
        y.assign(rows, 0.0);
        for (size_t r = 0; r < rows; ++r)
            for (size_t c = 0; c < cols; ++c) y[r] += A[r][c] * x[c];
    };
    p.adjoint = [&](const Vector& y, Vector& x) {
        x.assign(cols, 0.0);
        for (size_t r = 0; r < rows; ++r)
            for (size_t c = 0; c < cols; ++c) x[c] += A[r][c] * y[r];
    };
    p.diagonal.assign(cols, 0.0);
    for (size_t r = 0; r < rows; ++r)
        for (size_t c = 0; c < cols; ++c) p.diagonal[c] += A[r][c] * A[r][c];
    SolveControl sc;
    sc.max_iterations = 100;
    sc.tolerance = 1e-10;
    SolveResult r = SolveCgls(p, sc);
    Vector want = NormalEquations(A, b, ridge);
    for (size_t c = 0; c < cols; ++c) EXPECT_NEAR(r.x[c], want[c], 1e-7 * (1 + std::abs(want[c]))) << c;
    EXPECT_LE(r.iterations, int(cols) + 2);  // exact arithmetic: at most n steps
    // Preconditioned by blocks of A^T A: the same solution; with one block holding all of it
    // (the exact normal matrix), in one step.
    for (size_t block : {size_t(3), cols}) {
        LeastSquaresProblem pb = p;
        pb.block = block;
        pb.blocks.assign(cols * block, 0.0);
        for (size_t k = 0; k < cols / block; ++k)
            for (size_t i = 0; i < block; ++i)
                for (size_t j = 0; j < block; ++j)
                    for (size_t row = 0; row < rows; ++row)
                        pb.blocks[(k * block + i) * block + j] += A[row][k * block + i] * A[row][k * block + j];
        SolveResult rb = SolveCgls(pb, sc);
        for (size_t c = 0; c < cols; ++c)
            EXPECT_NEAR(rb.x[c], want[c], 1e-7 * (1 + std::abs(want[c]))) << block << " " << c;
        if (block == cols) EXPECT_LE(rb.iterations, 2);
        else EXPECT_LE(rb.iterations, r.iterations);
    }
    // Adam on the same objective gets close to the same point, with many more passes.
    SolveControl sa;
    sa.max_iterations = 3000;
    AdamOptions ao;
    ao.final_fraction = 1e-3;
    SolveResult a = SolveAdam(p, sa, ao);
    double err = 0, norm = 0;
    for (size_t c = 0; c < cols; ++c) {
        err += std::pow(a.x[c] - want[c], 2);
        norm += want[c] * want[c];
    }
    EXPECT_LT(std::sqrt(err / norm), 0.05);
}

}  // namespace
}  // namespace groomlight::stage2
