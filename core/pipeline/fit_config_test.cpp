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

// Values that once crashed or hung a worker are refused at parse time, naming the field.
TEST(FitConfig, EveryFieldIsCheckedByValue) {
    const std::pair<const char*, const char*> cases[] = {
        {R"({"sigma_volume": [0, 8, 8]})", "/sigma_volume element 0 must be in [1, 64], found 0"},
        {R"({"sigma_volume": [-1, 8, 8]})", "/sigma_volume element 0 must be in [1, 64]"},
        {R"({"sigma_volume": [4096, 4096, 4096]})", "/sigma_volume element 0 must be in [1, 64]"},
        {R"({"rotation_volume": [64, 64, 64]})", "/rotation_volume has 262144 texels, over the limit of 65536"},
        {R"({"sigma_volume": [4, 8]})", "/sigma_volume must be [layers, height, width]"},
        {R"({"cache_spp": 100000})", "/cache_spp must be in [1, 4096], found 100000"},
        {R"({"iterations": 1.5})", "/iterations must be an integer"},
        {R"({"iterations": 0})", "/iterations must be in [1, 100000]"},
        {R"({"seed": -3})", "/seed must be in [0, "},
        {R"({"start_eta": 2.5})", "/start_eta must be in ["},
        {R"({"start_sigma_a": [0.5, -1, 1]})", "/start_sigma_a element 1 must be in ["},
        {R"({"bounce_candidates": []})", "/bounce_candidates must be a list of 1 to 64 numbers"},
        {R"({"bounce_candidates": [4, 0]})", "/bounce_candidates element 1 must be in [1, 64]"},
        {R"({"stage2": {"view_degrees": [4]}})", "/stage2/view_degrees element 0 must be in [0, 3]"},
        {R"({"stage2": {"segments": 1000000}})", "/stage2/segments must be in [1, 64]"},
        {R"({"stage2": {"strand_fraction": 0}})", "/stage2/strand_fraction must be in ["},
    };
    for (const auto& [text, expected] : cases) {
        EXPECT_NE(MessageOf(text).find(expected), std::string::npos) << text << " -> " << MessageOf(text);
    }
}

TEST(FitConfig, DeepNestingIsRefusedBeforeParsing) {
    std::string deep = R"({"stage2": )" + std::string(200000, '[') + std::string(200000, ']') + "}";
    EXPECT_NE(MessageOf(deep).find("JSON nests deeper than 64 levels"), std::string::npos);
}

// What a scheduler gets: read with the fit's other keys, checked by value (it reaches sbatch's
// command line), and left out of what a bundle records.
TEST(FitConfig, ResourcesAreReadCheckedAndNotRecorded) {
    FitConfig c;
    ASSERT_TRUE(
        ApplyFitConfigText(
            R"({"iterations": 5, "resources": {"nodes": 2, "tasks": 4, "partition": "gpu-a.1", "time_limit": "1-02:00:00"}})",
            "t", c)
            .ok());
    EXPECT_EQ(c.resources.nodes, 2);
    EXPECT_EQ(c.resources.tasks, 4);
    EXPECT_EQ(c.resources.partition, "gpu-a.1");
    EXPECT_EQ(c.resources.time_limit, "1-02:00:00");
    EXPECT_FALSE(nlohmann::json::parse(FitConfigToJson(c)).contains("resources"));
    EXPECT_NE(MessageOf(R"({"resources": {"partition": "a b; rm -rf /"}})").find("/resources/partition must be"),
              std::string::npos);
    EXPECT_NE(MessageOf(R"j({"resources": {"time_limit": "$(id)"}})j").find("/resources/time_limit must be"),
              std::string::npos);
    EXPECT_NE(MessageOf(R"({"resources": {"tasks": 0}})").find("/resources/tasks must be in [1, 65536]"),
              std::string::npos);
    EXPECT_NE(MessageOf(R"({"resources": {"nodes": 3, "tasks": 2}})").find("must be at least /resources/nodes"),
              std::string::npos);
    EXPECT_NE(MessageOf(R"({"resources": {"cpus": 3}})").find("unknown key /resources/cpus"), std::string::npos);
}

}  // namespace
}  // namespace groomlight::pipeline
