// Stage 1 with default settings on pbrt_lite, a capture rendered by pbrt-v3 with a known
// homogeneous Chiang material: the fit must land near that material. The tolerances are what
// the defaults hold on this capture (docs/stage1.md, "Recovery on pbrt_lite"), looser than the
// 5 % that the clean synthetic capture meets: beta_n and eta lie in a valley that this
// capture's data barely resolves, and the fit still wanders along it by about 10 % and 0.06.
#include <cmath>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/stage1/stage1_fit.h"

namespace fs = std::filesystem;
using namespace groomlight;

TEST(PbrtRecovery, DefaultStage1FitLandsNearTheMaterialPbrtRendered) {
    const fs::path dir = fs::path(GROOMLIGHT_SHARED_DATA) / "pbrt_lite";
    auto cap = capture::LoadCapture(dir);
    ASSERT_TRUE(cap.ok()) << cap.status();
    auto r = stage1::FitStage1(*cap, stage1::Stage1Options{});
    ASSERT_TRUE(r.ok()) << r.status();
    std::ifstream in(dir / "truth.json");  // read by this test only, never by a fit
    const auto truth = nlohmann::json::parse(in)["material"];
    // The strands' absorption: the geometric mean over their points (the volume may vary).
    const stage1::Stage1Params& p = r->params;
    Vec3d log_sum;
    for (const Vec3f& uvw : r->point_uvw) {
        const Vec3d s = p.SigmaAt(stage1::VolumeStencil(p.sigma_size(), uvw));
        log_sum += Vec3d(std::log(s.x), std::log(s.y), std::log(s.z));
    }
    const double n = double(r->point_uvw.size());
    const Vec3d sigma(std::exp(log_sum.x / n), std::exp(log_sum.y / n), std::exp(log_sum.z / n));
    std::printf("beta_m %.4f beta_n %.4f alpha %.3f eta %.4f sigma_a %.4f %.4f %.4f, %d bounces\n", p.beta_m(),
                p.beta_n(), p.alpha_degrees(), p.eta(), sigma.x, sigma.y, sigma.z, r->bounces_used);
    // Before the volume's mean moved as one parameter and the loss became L2, the defaults ended
    // at beta_m +31 % and sigma_a +54 / +29 / +3 %.
    EXPECT_NEAR(p.beta_m(), double(truth["beta_m"]), 0.08 * double(truth["beta_m"]));
    EXPECT_NEAR(p.beta_n(), double(truth["beta_n"]), 0.12 * double(truth["beta_n"]));
    EXPECT_NEAR(p.eta(), double(truth["eta"]), 0.08);
    for (size_t c = 0; c < 3; ++c) {
        const double want = truth["sigma_a_rgb"][c];
        EXPECT_NEAR(sigma[c], want, 0.08 * want) << "channel " << c;
    }
}
