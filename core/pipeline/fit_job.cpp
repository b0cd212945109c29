#include "core/pipeline/fit_job.h"

#include <nlohmann/json.hpp>

#include "core/base/process_memory.h"
#include "core/base/strings.h"
#include "core/bundle/asset_bundle.h"
#include "core/bundle/provenance.h"
#include "core/evaluation/heldout_eval.h"
#include "core/parallel/communicator.h"
#include "core/scene/frame_split.h"

namespace groomlight::pipeline {

namespace {

// The held-out PSNR a fit reports is eval's on the test split with eval's defaults (stage 1
// alone: fresh renders, linear, in the masks), so the summary and `eval` agree. The fit's own
// re-weighted validation estimate stays in the bundle under another name.
Status ScoreHeldOut(const capture::Capture& capture, const std::filesystem::path& out, int spp, bundle::AssetBundle& b,
                    stage1::Stage1Result& result, const parallel::Communicator* comm) {
    const scene::FrameSplit split(capture);
    size_t test = 0;
    for (size_t i = 0; i < capture.frames.size(); ++i) test += split.IsScoredTest(i);
    nlohmann::json metrics = {{"stage1_validation_psnr_db", result.heldout_psnr_db}};
    result.heldout_psnr_db = 0;
    if (test > 0 && spp > 0) {
        evaluation::EvalOptions eo;
        eo.with_residual = false;
        eo.spp = spp;
        eo.comm = comm;
        GROOMLIGHT_ASSIGN_OR_RETURN(evaluation::EvalReport report,
                                    evaluation::EvaluateBundle(capture.directory, out, eo));
        result.heldout_psnr_db = report.all.linear_psnr_db;
        result.heldout_frames = size_t(report.all.frames);
        metrics["stage1_heldout_psnr_db"] = report.all.linear_psnr_db;
        metrics["stage1_heldout"] = {{"as", "groomlight eval --no-residual (test split, linear PSNR in the masks)"},
                                     {"frames", report.all.frames},
                                     {"spp", report.spp},
                                     {"bounces", report.bounces},
                                     {"display_psnr_db", report.all.score.psnr_db}};
    }
    if (comm && !comm->is_root()) return Status();  // the root writes
    GROOMLIGHT_RETURN_IF_ERROR(b.Merge(nlohmann::json{{"metrics", metrics}}.dump()));
    return bundle::WriteBundle(out, b);
}

// The final fit's curves, for `groomlight report`.
nlohmann::json CurvesJson(const stage1::FitCurves& c, const stage1::Stage1Options& o) {
    return {{"of", "the final fit (the chosen variant on every training frame)"},
            {"batch_loss",
             {{"what",
               StrCat(o.loss == stage1::LossKind::kL1 ? "L1" : "L2",
                      " in the masks over each iteration's batch, plus the smoothness terms")},
              {"values", c.batch_loss}}},
            {"validation",
             {{"what", "mean PSNR of re-weighted estimates of the held-out frames (linear, in the masks)"},
              {"iterations", c.validated_at},
              {"psnr_db", c.validation_psnr_db}}}};
}

// The absorption the selection kept: homogeneous (when it was a candidate) or a volume, each
// candidate resolution's score (null: not fitted, a phase an older checkpoint skipped).
nlohmann::json AbsorptionJson(const stage1::CorrectiveChoice& c, double tolerance_db) {
    auto size = [](const stage1::VolumeSize& v) { return nlohmann::json{v.layers, v.height, v.width}; };
    nlohmann::json resolutions = nlohmann::json::array();
    for (size_t k = 0; k < c.volume_sizes.size(); ++k) {
        const double db = c.volume_db[k];
        resolutions.push_back({{"size", size(c.volume_sizes[k])},
                               {"heldback_psnr_db", db == stage1::kNotFitted ? nlohmann::json() : nlohmann::json(db)}});
    }
    nlohmann::json j = {{"selected_by", "held-back training lights (every n-th), fresh renders"},
                        {"volume_kept", c.volume_kept},
                        {"heldback_psnr_volume_db", c.nocorr_db},
                        {"resolutions", resolutions},
                        {"tolerance_db", tolerance_db}};
    if (c.volume_tried) j["heldback_psnr_homogeneous_db"] = c.orig_db;
    if (c.volume_kept) j["volume_size"] = size(c.volume_sizes[size_t(c.level)]);
    return j;
}

}  // namespace

StatusOr<stage1::Stage1Result> RunStage1Job(const capture::Capture& capture, const FitConfig& config,
                                            const std::filesystem::path& out, const std::string& generator,
                                            const stage1::Stage1Control& control) {
    std::error_code ec;
    std::filesystem::create_directories(out, ec);
    if (ec) return absl::PermissionDeniedError(StrCat("'", out.string(), "': ", ec.message()));
    GROOMLIGHT_ASSIGN_OR_RETURN(stage1::Stage1Result result, stage1::FitStage1(capture, config.stage1, control));
    bundle::AssetBundle b = bundle::Stage1Bundle(result.params, capture);
    if (control.comm && !control.comm->is_root()) {  // every rank fitted the same; the root writes
        if (control.comm->AnyFailed(false)) return absl::AbortedError("stage 1: the root could not write the bundle");
        GROOMLIGHT_RETURN_IF_ERROR(ScoreHeldOut(capture, out, config.stage1.heldout_spp, b, result, control.comm));
        return result;
    }
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string capture_digest, bundle::CaptureDigest(capture));
    // Nothing machine-specific (paths, hosts) goes in: a served fit and a local one of the same
    // capture and seed write the same bundle, up to the timing metrics.
    nlohmann::json extra = {{"provenance",
                             {{"variant", stage1::VariantName(config.stage1.variant)},
                              {"iterations", result.iterations_run},
                              {"seed", config.stage1.seed},
                              {"gains_fitted", config.stage1.lr_gains > 0},
                              {"head_albedo",
                               !capture.head                             ? "no head"
                                   : stage1::HeadAlbedoIsFitted(capture) ? "fitted"
                                   : capture.head->albedo                ? "from the manifest"
                                                                         : "the manifest's albedo_texture"},
                              {"generator", generator},
                              {"capture_digest", capture_digest},
                              {"software", bundle::SoftwareVersion()},
                              {"fit_config", nlohmann::json::parse(FitConfigToJson(config))}}},
                            {"metrics",
                             {{"stage1_final_loss", result.final_loss},
                              {"stage1_initial_loss_mean", result.initial_loss_mean},
                              {"stage1_final_loss_mean", result.final_loss_mean},
                              {"stage1_seconds", result.seconds},
                              {"stage1_peak_rss_mib", PeakRssMiB()},
                              {"stage1_cache_refreshes", result.cache_refreshes},
                              {"stage1_resumed_from", result.resumed_from}}},
                            {"curves", {{"stage1", CurvesJson(result.curves, config.stage1)}}}};
    const stage1::CorrectiveChoice& c = result.correctives;
    if (c.tried) {
        // Model economy: whether the volume and the correctives paid on this scene, and by how much.
        extra["correctives"] = {{"selected_by", "held-back training lights (every n-th), fresh renders"},
                                {"kept", c.kept},
                                {"heldback_psnr_with_db", c.full_db},
                                {"heldback_psnr_without_db", c.without_db},
                                {"tolerance_db", config.stage1.corrective_tolerance_db},
                                {"frames", c.frames}};
        extra["absorption"] = AbsorptionJson(c, config.stage1.corrective_tolerance_db);
    }
    // The walk's depth renders of this bundle use (chosen per scene unless FIT.json fixed it).
    extra["model"] = {{"bounces", result.bounces_used}};
    const stage1::BounceChoice& bc = result.bounces;
    if (bc.tried) {
        extra["model"]["bounce_selection"] = {
            {"selected_by", "light missing from each candidate's render against a deeper one, after a short fit"},
            {"candidates", bc.candidates},
            {"missing_light_fraction", bc.missing},
            {"reference_bounces", bc.reference},
            {"tolerance", config.stage1.bounce_tolerance}};
    }
    Status written = b.Merge(extra.dump());
    if (written.ok()) written = bundle::WriteBundle(out, b);
    // The other ranks wait for the bundle, which they score with the root.
    if (control.comm && control.comm->AnyFailed(!written.ok())) return written;
    GROOMLIGHT_RETURN_IF_ERROR(written);
    GROOMLIGHT_RETURN_IF_ERROR(ScoreHeldOut(capture, out, config.stage1.heldout_spp, b, result, control.comm));
    return result;
}

StatusOr<stage2::Stage2Result> RunStage2Job(const capture::Capture& capture, const FitConfig& config,
                                            const std::filesystem::path& out, const stage2::Stage2Control& control) {
    auto assets = bundle::ReadBundle(out);
    if (!assets.ok())
        return Status(assets.status().code(),
                      StrCat("stage 2 needs a stage-1 bundle in '", out.string(), "': ", assets.status().message()));
    if (assets->stage1.num_lights() != capture.lights.size())
        return absl::InvalidArgumentError(StrCat("the stage-1 bundle in '", out.string(), "' has gains for ",
                                                 assets->stage1.num_lights(), " lights but the capture has ",
                                                 capture.lights.size(), ": fitted on another capture?"));
    stage2::Stage2Options o = config.stage2;
    o.bounces = bundle::BundleBounces(*assets, config.stage1.bounces);
    o.rr_depth = config.stage1.rr_depth;
    if (o.checkpoint.empty()) o.checkpoint = out / "stage2.ckpt";
    GROOMLIGHT_ASSIGN_OR_RETURN(stage2::Stage2Result result, stage2::FitStage2(capture, assets->stage1, o, control));
    if (control.comm && !control.comm->is_root()) return result;  // the root writes
    bundle::Residual residual;
    if (!result.dropped) residual.model = result.model;
    residual.whole_image = result.whole_image;
    residual.section_json = stage2::ResidualSectionJson(result);
    assets->residual = std::move(residual);
    GROOMLIGHT_RETURN_IF_ERROR(
        assets->Merge(nlohmann::json{{"metrics", {{"stage2_peak_rss_mib", PeakRssMiB()}}}}.dump()));
    GROOMLIGHT_RETURN_IF_ERROR(bundle::WriteBundle(out, *assets));
    return result;
}

}  // namespace groomlight::pipeline
