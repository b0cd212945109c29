// groomlight fit --local: fit both stages on this machine (the service runs the same jobs).
#include <unistd.h>

#include <tbb/global_control.h>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <thread>

#include "client/commands/commands.h"
#include "client/commands/progress.h"
#include "core/base/process_memory.h"
#include "core/base/strings.h"
#include "core/capture/manifest.h"
#include "core/parallel/communicator.h"
#include "core/pipeline/fit_estimate.h"
#include "core/pipeline/fit_job.h"

namespace groomlight::cli {
namespace {

struct FitArgs {
    std::string capture, out, config, variant, checkpoint, stage = "both";
    std::optional<int> iterations;
    int threads = 0;
    bool resume = false, quiet = false, estimate_only = false, json = false;
};

// --variant and --iterations over the configuration.
Status ApplyOverrides(const FitArgs& a, stage1::Stage1Options& o) {
    if (!a.variant.empty()) { GROOMLIGHT_ASSIGN_OR_RETURN(o.variant, stage1::ParseVariant(a.variant)); }
    if (a.iterations) {
        if (*a.iterations < 1 || *a.iterations > 1000000)
            return absl::InvalidArgumentError(StrCat("--iterations ", *a.iterations, ": 1 to 1000000"));
        o.iterations = *a.iterations;
    }
    return Status();
}

// What each stage to run will cost at most (fit_estimate.h), as the daemon checks it at admission.
Status PrintEstimate(const FitArgs& a, const capture::Capture& cap, const pipeline::FitConfig& config) {
    GROOMLIGHT_ASSIGN_OR_RETURN(pipeline::SceneExtent extent, pipeline::MeasureSceneExtent(cap));
    for (int stage : {1, 2}) {
        if ((stage == 1 && a.stage == "2") || (stage == 2 && a.stage == "1")) continue;
        pipeline::FitEstimate e = pipeline::EstimateJob(cap, extent, config, stage);
        if (a.json) {
            nlohmann::json terms = nlohmann::json::object();
            for (const pipeline::CostTerm& t : e.memory) terms[t.what] = t.bytes;
            PrintJsonLine(
                {{"stage", stage},
                 {"estimate", {{"peak_bytes", e.peak_bytes()}, {"core_seconds", e.core_seconds}, {"memory", terms}}}});
        } else {
            std::cout << "stage " << stage << " estimate: " << e.Describe() << "\n";
        }
    }
    return Status();
}

// How a stage ran over the ranks, for --json (collective: every rank calls it): their number,
// the doubles summed over them since `reduced_before` and each rank's peak memory.
nlohmann::json RankFigures(const parallel::Communicator& comm, uint64_t reduced_before, double reducing_before) {
    const uint64_t reduced = comm.values_reduced() - reduced_before;
    const double reducing = comm.seconds_reducing() - reducing_before;  // the root's
    std::vector<double> peak(size_t(comm.size()), 0.0);
    peak[size_t(comm.rank())] = PeakRssMiB();  // one rank per slot: the sum is exact
    comm.SumInPlace(peak);
    return {{"ranks", comm.size()},
            {"bytes_reduced", reduced * sizeof(double)},
            {"seconds_reducing", reducing},
            {"peak_rss_mib_per_rank", peak}};
}

// The absorption the model selection kept, with every candidate's score on the held-back frames.
void PrintAbsorption(const stage1::CorrectiveChoice& c) {
    const stage1::VolumeSize& kept = c.volume_sizes[size_t(c.level)];
    std::cout << "  absorption "
              << (c.volume_kept ? "volume " + stage1::VolumeSizeName(kept) : std::string("homogeneous")) << ":";
    if (c.volume_tried) std::cout << " " << Db(c.orig_db) << " homogeneous,";
    for (size_t k = 0; k < c.volume_sizes.size(); ++k)
        if (c.volume_db[k] != stage1::kNotFitted)
            std::cout << " " << Db(c.volume_db[k]) << " " << stage1::VolumeSizeName(c.volume_sizes[k]) << ",";
    std::cout << " on " << c.frames << " held-back frames\n";
}

int RunStage1(const FitArgs& a, const capture::Capture& cap, pipeline::FitConfig& config,
              const parallel::Communicator& comm) {
    const uint64_t reduced_before = comm.values_reduced();
    const double reducing_before = comm.seconds_reducing();
    stage1::Stage1Options& o = config.stage1;
    o.checkpoint =
        a.checkpoint.empty() ? std::filesystem::path(a.out) / "stage1.ckpt" : std::filesystem::path(a.checkpoint);
    if (o.checkpoint_every == 0) o.checkpoint_every = 25;
    stage1::Stage1Control control;
    control.resume = a.resume;
    control.comm = &comm;
    if (!a.quiet) {
        bool tty = isatty(STDERR_FILENO) != 0;
        control.progress = [tty, last = std::string()](const stage1::Stage1Progress& p) mutable {
            if (tty && p.phase != last && !last.empty()) std::cerr << "\n";  // a new bar per phase
            last = p.phase;
            if (!tty && p.iteration != p.total && (p.iteration * 10) / p.total == ((p.iteration - 1) * 10) / p.total)
                return;
            std::string detail = StrCat("loss ", p.loss);
            if (p.heldout_psnr_db != 0) detail += StrCat(", ", HeldOutLabel("stage 1"), " ", Db(p.heldout_psnr_db));
            DrawBar(tty, p.phase.empty() ? "stage 1" : StrCat("stage 1, ", p.phase), p.iteration, p.total, detail,
                    p.elapsed_s, p.eta_s);
        };
    }
    auto result = pipeline::RunStage1Job(cap, config, a.out, "groomlight fit --local", control);
    if (!a.quiet) std::cerr << "\n";
    if (!result.ok()) return ReportError(result.status());
    const nlohmann::json ranks = RankFigures(comm, reduced_before, reducing_before);
    if (!comm.is_root()) return 0;  // the root reports and writes
    if (a.json) {
        const stage1::Stage1Params& q = result->params;
        PrintJsonLine(
            {{"stage", 1},
             {"iterations", result->iterations_run},
             {"seconds", result->seconds},
             {"heldout_psnr_db", result->heldout_psnr_db},
             {"heldout_frames", result->heldout_frames},
             {"heldout", "linear PSNR in the masks on the test frames, as eval --no-residual"},
             {"beta_m", q.beta_m()},
             {"beta_n", q.beta_n()},
             {"alpha_degrees", q.alpha_degrees()},
             {"eta", q.eta()},
             {"bounces", result->bounces_used},
             {"correctives", result->correctives.tried ? (result->correctives.kept ? "kept" : "dropped") : "not tried"},
             {"absorption", result->params.sigma_size().texels() > 1 ? "volume" : "homogeneous"},
             {"parameters", q.size()},
             {"parallel", ranks},
             {"assets", a.out}});
        return 0;
    }
    std::cout << "stage 1: " << result->iterations_run << " iterations in " << std::round(result->seconds * 10) / 10
              << " s, held-out PSNR " << Db(result->heldout_psnr_db) << " (linear, in the masks, "
              << result->heldout_frames << " test frames, as eval --no-residual reports)\n"
              << "  beta_m " << result->params.beta_m() << ", beta_n " << result->params.beta_n() << ", alpha "
              << result->params.alpha_degrees() << " deg, eta " << result->params.eta() << "\n"
              << "  assets   " << a.out << "/appearance.json, sigma_a.exr, rotation.exr\n";
    if (const stage1::CorrectiveChoice& c = result->correctives; c.tried) PrintAbsorption(c);
    if (const stage1::CorrectiveChoice& c = result->correctives; c.tried)
        std::cout << "  rotation correctives " << (c.kept ? "kept" : "dropped") << ": " << Db(c.full_db) << " with, "
                  << Db(c.without_db) << " without, on " << c.frames << " held-back frames\n";
    return 0;
}

int RunStage2(const FitArgs& a, const capture::Capture& cap, const pipeline::FitConfig& config,
              const parallel::Communicator& comm) {
    stage2::Stage2Control control;
    control.resume = a.resume;
    control.comm = &comm;
    const uint64_t reduced_before = comm.values_reduced();
    const double reducing_before = comm.seconds_reducing();
    if (!a.quiet) {
        bool tty = isatty(STDERR_FILENO) != 0;
        control.progress = [tty, last = std::string()](const stage2::Stage2Progress& p) mutable {
            if (p.phase != last && !last.empty()) std::cerr << (tty ? "\n" : "");
            bool changed = p.phase != last;
            last = p.phase;
            if (!tty && !changed && p.phase == "targets" && p.step != p.total) return;
            std::string label = p.phase == "targets" ? "stage 2 targets"
                : p.phase == "evaluate"              ? "stage 2 held-out"
                                                     : "stage 2 models";
            std::string detail = p.phase == "targets"
                ? "stage-1 renders"
                : StrCat("train MSE ", p.loss, " held-back ", Db(p.heldout_psnr_db));
            if (!tty && p.phase != "targets" && !changed) return;
            DrawBar(tty, label, p.step, p.total, detail, p.elapsed_s, p.eta_s);
        };
    }
    auto result = pipeline::RunStage2Job(cap, config, a.out, control);
    if (!a.quiet) std::cerr << "\n";
    if (!result.ok()) return ReportError(result.status());
    const nlohmann::json ranks = RankFigures(comm, reduced_before, reducing_before);
    if (!comm.is_root()) return 0;
    const stage2::Candidate& c = result->candidates[result->chosen];
    if (a.json) {
        PrintJsonLine({{"stage", 2},
                       {"models_tried", result->candidates.size()},
                       {"seconds", result->seconds},
                       {"chosen", c.config.ToString()},
                       {"coefficients", c.coefficients},
                       {"dropped", result->dropped},
                       {"heldout_psnr_stage1_db", result->heldout_psnr_stage1_db},
                       {"heldout_psnr_db", result->heldout_psnr_db},
                       {"heldout_frames", result->heldout_frames},
                       {"passes", result->passes},
                       {"parallel", ranks},
                       {"assets", a.out}});
        return 0;
    }
    std::cout << "stage 2: " << result->candidates.size() << " models tried in "
              << std::round(result->seconds * 10) / 10 << " s (" << result->passes << " passes); chose "
              << c.config.ToString() << ", ridge " << c.ridge << ", " << c.coefficients
              << " coefficients (the paper's configuration would need " << result->paper_coefficients << ")\n"
              << "  held-out PSNR: stage 1 " << Db(result->heldout_psnr_stage1_db) << ", stage 1 + residual "
              << Db(result->heldout_psnr_db) << " over " << result->heldout_frames << " frames\n";
    for (bool novel_light : {false, true}) {
        stage2::HeldOutMeans m = stage2::MeanHeldOut(*result, novel_light);
        if (m.frames)
            std::cout << "    " << (novel_light ? "novel lights:             " : "novel views, known lights:")
                      << " stage 1 " << Db(m.psnr_stage1_db) << ", with residual " << Db(m.psnr_db) << " (" << m.frames
                      << " frames)\n";
    }
    if (result->dropped)
        std::cout << "  residual dropped: it gained " << Db(c.validation_gain_db)
                  << " over none on the held-back frames; the bundle renders stage 1 alone\n"
                  << "  assets   " << a.out << "/appearance.json (residual: the selection record)\n";
    else std::cout << "  assets   " << a.out << "/residual.bin, appearance.json (residual)\n";
    return 0;
}

int RunFitOnThisRank(FitArgs a, const parallel::Communicator& comm) {
    if (!comm.is_root()) a.quiet = true;  // one rank speaks
    if (a.stage != "1" && a.stage != "2" && a.stage != "both")
        return ReportError(absl::InvalidArgumentError(StrCat("--stage '", a.stage, "': expected 1, 2 or both")));
    auto cap = capture::LoadCapture(a.capture);
    if (!cap.ok()) return ReportError(cap.status());
    pipeline::FitConfig config;
    if (!a.config.empty()) {
        Status s = pipeline::ApplyFitConfigFile(a.config, config);
        if (!s.ok()) return ReportError(Status(s.code(), StrCat("--config ", s.message())));
    }
    if (Status s = ApplyOverrides(a, config.stage1); !s.ok()) return ReportError(s);
    if (a.out.empty() && !a.estimate_only)
        return ReportError(absl::InvalidArgumentError("-o/--out: the bundle directory is required"));
    if (a.estimate_only || !a.quiet) {
        if (Status s = PrintEstimate(a, *cap, config); !s.ok()) return ReportError(s);
        if (a.estimate_only) return 0;
    }
    std::error_code ec;
    std::filesystem::create_directories(a.out, ec);
    if (ec) return ReportError(absl::PermissionDeniedError(StrCat("-o '", a.out, "': ", ec.message())));
    if (a.stage != "2") {
        int rc = RunStage1(a, *cap, config, comm);
        if (rc != 0 || a.stage == "1") return rc;
    }
    comm.Barrier();  // the root's stage-1 bundle is written: every rank reads it
    return RunStage2(a, *cap, config, comm);
}

// Under mpirun or srun every rank runs this; a rank that fails ends them all (MPI_Abort), so
// that no rank waits forever on a sum the failed one will never join.
int RunFit(const FitArgs& a) {
    const parallel::Communicator& comm = parallel::WorldCommunicator();
    tbb::global_control threads(tbb::global_control::max_allowed_parallelism, parallel::ThreadsPerRank(a.threads));
    int rc = RunFitOnThisRank(a, comm);
    if (rc != 0 && comm.size() > 1) comm.Abort(rc);
    parallel::FinishParallel();
    return rc;
}

}  // namespace

void AddFitCommands(CLI::App& app, Runner& run) {
    auto args = std::make_shared<FitArgs>();
    CLI::App* cmd = app.add_subcommand(
        "fit",
        "Fit the appearance of a capture. --local runs here: stage 1 (Chiang BSDF with absorption volume, "
        "rotation correctives and light gains, by re-weighted cached path tracing), then stage 2 (a residual of "
        "dual-level SH on Gaussians along the strands, a linear solve with the model size chosen on held-back lights "
        "and a held-back camera, dropped when it gains nothing there); "
        "writes the asset bundle. Under mpirun -np N (or srun) both stages split every frame's rows over the N "
        "ranks (stage 1 sums its gradient each iteration, stage 2 its solver's A^T r and inner products); rank 0 "
        "prints, checkpoints and writes the bundle.");
    cmd->add_option("--local", args->capture, "Capture directory to fit on this machine")->required();
    cmd->add_option("-o,--out", args->out, "Asset bundle directory to write (required unless --estimate)");
    cmd->add_option("--stage", args->stage,
                    "1 (physically based fit), 2 (light-aware residual on the stage-1 bundle in -o) or both")
        ->check(CLI::IsMember({"1", "2", "both"}))
        ->capture_default_str();
    cmd->add_option("--variant", args->variant,
                    "orig (homogeneous sigma_a), nocorr (volume), full (the default: the smallest of homogeneous, "
                    "volume at two resolutions, and volume with rotation correctives whose larger steps gain "
                    "nothing on held-back training lights; five fits, see select_correctives, select_volume and "
                    "volume_levels in FIT.json)")
        ->check(CLI::IsMember({"orig", "nocorr", "full"}));
    cmd->add_option(
        "--config", args->config,
        "JSON fit configuration (iterations, batch, loss, volumes, rates, ...; stage-2 keys under \"stage2\")");
    cmd->add_option("--iterations", args->iterations, "Iterations (overrides --config)");
    cmd->add_option("--checkpoint", args->checkpoint, "Checkpoint file (default OUT/stage1.ckpt, every 25 iterations)");
    cmd->add_option("--threads", args->threads,
                    "Threads per process (default: every core, shared among the MPI ranks on this machine)")
        ->check(CLI::Range(0, 4096));
    cmd->add_flag("--resume", args->resume, "Continue from the checkpoint when it exists");
    cmd->add_flag("--quiet", args->quiet, "No progress bar and no estimate");
    cmd->add_flag("--json", args->json,
                  "Print one JSON object per stage (its estimate first, then its result) and nothing else on stdout");
    cmd->add_flag("--estimate", args->estimate_only,
                  "Only print what each stage will cost at most (memory, core time), as the server checks at "
                  "admission, and exit");
    cmd->callback([args, &run] { run = [args] { return RunFit(*args); }; });
}

}  // namespace groomlight::cli
