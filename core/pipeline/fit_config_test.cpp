#include "core/pipeline/fit_config.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace groomlight::pipeline {
namespace {

std::string MessageOf(const std::string& text) {
    FitConfig c;
    Status s = ApplyFitConfigText(text, "FIT.json", c);
    return s.ok() ? "" : std::string(s.message());
}

TEST(FitConfig, EveryKeyReadsWhatItWrites) {
    FitConfig c;
    const std::string text = R"({"variant": "nocorr", "iterations": 7, "loss": "l2", "sigma_volume": [2, 3, 5],
        "lr_gains": 0, "seed": 12345678901, "use_back_lit": true,
        "stage2": {"solver": "adam", "view_degrees": [1, 2], "anchors": 3, "ridge": 0.5, "block_preconditioner_limit": 99}})";
    ASSERT_TRUE(ApplyFitConfigText(text, "FIT.json", c).ok());
    EXPECT_EQ(c.stage1.variant, stage1::Variant::kNoCorr);
    EXPECT_EQ(c.stage1.iterations, 7);
    EXPECT_EQ(c.stage1.loss, stage1::LossKind::kL2);
    EXPECT_EQ(c.stage1.sigma_volume.width, 5);
    EXPECT_EQ(c.stage1.seed, 12345678901u);
    EXPECT_EQ(c.stage2.solver, stage2::Solver::kAdam);
    EXPECT_EQ(c.stage2.view_degrees, (std::vector<int>{1, 2}));
    EXPECT_EQ(c.stage2.model.anchors, 3);
    // The written configuration holds every value and reads back to itself.
    const std::string written = FitConfigToJson(c);
    auto j = nlohmann::json::parse(written);
    EXPECT_EQ(j["variant"], "nocorr");
    EXPECT_EQ(j["sigma_volume"], nlohmann::json({2, 3, 5}));
    EXPECT_EQ(j["stage2"]["solver"], "adam");
    EXPECT_EQ(j["stage2"]["block_preconditioner_limit"], 99);
    EXPECT_TRUE(j.contains("corrective_tolerance_db"));
    FitConfig again;
    ASSERT_TRUE(ApplyFitConfigText(written, "written", again).ok());
    EXPECT_EQ(FitConfigToJson(again), written);
}

TEST(FitConfig, ErrorsNameTheKey) {
    EXPECT_NE(MessageOf(R"({"iterationz": 3})").find("unknown key /iterationz"), std::string::npos);
    EXPECT_NE(MessageOf(R"({"stage2": {"anchorz": 3}})").find("unknown key /stage2/anchorz"), std::string::npos);
    EXPECT_NE(MessageOf(R"({"iterations": "many"})").find("/iterations"), std::string::npos);
    EXPECT_NE(MessageOf(R"({"loss": "l3"})").find("/loss must be one of \"l1\", \"l2\""), std::string::npos);
    EXPECT_NE(MessageOf(R"({"stage2": {"solver": "lu"}})").find("/stage2/solver must be one of"), std::string::npos);
    EXPECT_NE(MessageOf(R"({"selection_light_every": 1})").find("selection_light_every"), std::string::npos);
    EXPECT_NE(MessageOf(R"([1])").find("not a JSON object"), std::string::npos);
    EXPECT_EQ(MessageOf(R"({})"), "");
}

}  // namespace
}  // namespace groomlight::pipeline
