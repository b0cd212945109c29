#include "core/pipeline/fit_config.h"

#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/base/strings.h"

namespace groomlight::pipeline {
namespace {

using nlohmann::json;

// The "stage2" object of a fit configuration.
Status ApplyStage2Config(const std::string& path, const json& j, stage2::Stage2Options& o) {
    if (!j.is_object()) return absl::InvalidArgumentError(StrCat("'", path, "': /stage2 must be an object"));
    for (auto it = j.begin(); it != j.end(); ++it) {
        const std::string& k = it.key();
        const json& v = *it;
        try {
            if (k == "select") o.select = v;
            else if (k == "view_degrees") o.view_degrees = v.get<std::vector<int>>();
            else if (k == "light_degrees") o.light_degrees = v.get<std::vector<int>>();
            else if (k == "anchor_counts") o.anchor_counts = v.get<std::vector<int>>();
            else if (k == "strand_fractions") o.strand_fractions = v.get<std::vector<double>>();
            else if (k == "view_degree") o.model.view_degree = v;
            else if (k == "light_degree") o.model.light_degree = v;
            else if (k == "anchors") o.model.anchors = v;
            else if (k == "strand_fraction") o.model.strand_fraction = v;
            else if (k == "segments") o.model.segments = v;
            else if (k == "tolerance_db") o.tolerance_db = v;
            else if (k == "min_gain_db") o.min_gain_db = v;
            else if (k == "ridge") o.ridge = v;
            else if (k == "ridges") o.ridges = v.get<std::vector<double>>();
            else if (k == "solver") {
                std::string name = v;
                if (name != "cgls" && name != "adam") return absl::InvalidArgumentError(StrCat("'", path, "': /stage2/solver must be \"cgls\" or \"adam\""));
                o.solver = name == "cgls" ? stage2::Solver::kCgls : stage2::Solver::kAdam;
            }
            else if (k == "block_preconditioner_limit") o.block_preconditioner_limit = v;
            else if (k == "max_iterations") o.max_iterations = v;
            else if (k == "patience") o.patience = v;
            else if (k == "validation_light_every") o.validation_light_every = v;
            else if (k == "validation_camera_every") o.validation_camera_every = v;
            else if (k == "target_spp") o.target_spp = v;
            else if (k == "eval_spp") o.eval_spp = v;
            else if (k == "seed") o.seed = v;
            else if (k == "shadowed") o.shadowed = v;
            else if (k == "whole_image") o.whole_image = v;
            else if (k == "bounces") o.bounces = v;
            else if (k == "rr_depth") o.rr_depth = v;
            else return absl::InvalidArgumentError(StrCat("'", path, "': unknown key /stage2/", k));
        } catch (const json::exception& e) {
            return absl::InvalidArgumentError(StrCat("'", path, "': /stage2/", k, ": ", e.what()));
        }
    }
    if (o.max_iterations < 1 || o.target_spp < 1 || o.eval_spp < 1 || o.model.segments < 1)
        return absl::InvalidArgumentError(StrCat("'", path, "': /stage2: max_iterations, target_spp, eval_spp and segments must be >= 1"));
    return Status();
}

// Fit configuration file: every key optional, unknown keys are errors naming them; stage-2
// settings live under "stage2".
Status ApplyFitConfigJson(const std::string& path, const json& j, stage1::Stage1Options& o, stage2::Stage2Options& o2) {
    if (!j.is_object()) return absl::InvalidArgumentError(StrCat("'", path, "': not a JSON object"));
    auto volume = [](const json& v, stage1::VolumeSize& s) {
        s.layers = v.at(0);
        s.height = v.at(1);
        s.width = v.at(2);
    };
    for (auto it = j.begin(); it != j.end(); ++it) {
        const std::string& k = it.key();
        const json& v = *it;
        try {
            if (k == "stage2") {
                GROOMLIGHT_RETURN_IF_ERROR(ApplyStage2Config(path, v, o2));
                continue;
            }
            if (k == "variant") {
                GROOMLIGHT_ASSIGN_OR_RETURN(o.variant, stage1::ParseVariant(v.get<std::string>()));
            }
            else if (k == "iterations") o.iterations = v;
            else if (k == "batch") o.batch = v;
            else if (k == "batch_cameras") o.batch_cameras = v;
            else if (k == "average_from") o.average_from = v;
            else if (k == "loss") {
                std::string l = v;
                if (l != "l1" && l != "l2") return absl::InvalidArgumentError(StrCat("'", path, "': /loss must be \"l1\" or \"l2\""));
                o.loss = l == "l1" ? stage1::LossKind::kL1 : stage1::LossKind::kL2;
            }
            else if (k == "sigma_volume") volume(v, o.sigma_volume);
            else if (k == "rotation_volume") volume(v, o.rotation_volume);
            else if (k == "max_rotation_degrees") o.max_rotation_degrees = v;
            else if (k == "lr_globals") o.lr_globals = v;
            else if (k == "lr_sigma") o.lr_sigma = v;
            else if (k == "lr_rotation") o.lr_rotation = v;
            else if (k == "lr_gains") o.lr_gains = v;
            else if (k == "final_lr_fraction") o.final_lr_fraction = v;
            else if (k == "smooth_sigma") o.smooth_sigma = v;
            else if (k == "smooth_rotation") o.smooth_rotation = v;
            else if (k == "cache_spp") o.cache_spp = v;
            else if (k == "refresh_every") o.refresh_every = v;
            else if (k == "refresh_spread") o.refresh_spread = v;
            else if (k == "retrace_every_iteration") o.retrace_every_iteration = v;
            else if (k == "validate_every") o.validate_every = v;
            else if (k == "patience") o.patience = v;
            else if (k == "checkpoint_every") o.checkpoint_every = v;
            else if (k == "seed") o.seed = v;
            else if (k == "bounces") o.bounces = v;
            else if (k == "rr_depth") o.rr_depth = v;
            else if (k == "select_correctives") o.select_correctives = v;
            else if (k == "use_back_lit") o.use_back_lit = v;
            else if (k == "selection_light_every") o.selection_light_every = v;
            else if (k == "selection_spp") o.selection_spp = v;
            else if (k == "corrective_tolerance_db") o.corrective_tolerance_db = v;
            else return absl::InvalidArgumentError(StrCat("'", path, "': unknown key /", k));
        } catch (const json::exception& e) {
            return absl::InvalidArgumentError(StrCat("'", path, "': /", k, ": ", e.what()));
        }
    }
    if (o.iterations < 1 || o.batch < 1 || o.cache_spp < 1 || o.bounces < 1 || o.selection_spp < 1)
        return absl::InvalidArgumentError(StrCat("'", path, "': iterations, batch, cache_spp, bounces and selection_spp must be >= 1"));
    if (o.selection_light_every < 2)
        return absl::InvalidArgumentError(StrCat("'", path, "': /selection_light_every must be >= 2 (1 would hold back every light)"));
    return Status();
}

}  // namespace

Status ApplyFitConfigText(const std::string& text, const std::string& source, FitConfig& config) {
    json j = json::parse(text, nullptr, false);
    if (j.is_discarded()) return absl::InvalidArgumentError(StrCat("'", source, "': not valid JSON"));
    return ApplyFitConfigJson(source, j, config.stage1, config.stage2);
}

Status ApplyFitConfigFile(const std::filesystem::path& path, FitConfig& config) {
    std::ifstream in(path);
    if (!in) return absl::NotFoundError(StrCat("'", path.string(), "': cannot read"));
    std::stringstream ss;
    ss << in.rdbuf();
    return ApplyFitConfigText(ss.str(), path.string(), config);
}

}  // namespace groomlight::pipeline
