// Service commands: upload, submit, watch, jobs list|delete, cancel/pause/resume/retry, captures, logs, gc,
// download and run (all of them in one go), talking to groomlightd over gRPC.
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>

#include <google/protobuf/util/json_util.h>
#include <nlohmann/json.hpp>

#include "client/commands/commands.h"
#include "client/commands/progress.h"
#include "client/service/service_client.h"
#include "core/base/strings.h"
#include "core/capture/manifest.h"
#include "core/scene/capture_validation.h"
#include "core/pipeline/fit_config.h"

namespace groomlight::cli {
namespace {

namespace fs = std::filesystem;

struct ConnectArgs {
    std::string server, token, tls_ca;
    bool json = false, quiet = false;
    client::ConnectOptions Options() const {
        client::ConnectOptions o;
        const char* env_server = std::getenv("GROOMLIGHT_SERVER");
        const char* env_token = std::getenv("GROOMLIGHT_TOKEN");
        o.server = !server.empty() ? server : env_server ? env_server : "127.0.0.1:50151";
        o.token = !token.empty() ? token : env_token ? env_token : "";
        o.tls_ca = tls_ca;
        return o;
    }
};

void AddConnectOptions(CLI::App* cmd, ConnectArgs& c) {
    cmd->add_option("--server", c.server, "groomlightd address (default $GROOMLIGHT_SERVER or 127.0.0.1:50151)");
    cmd->add_option("--token", c.token, "Bearer token (default $GROOMLIGHT_TOKEN)");
    cmd->add_option("--tls-ca", c.tls_ca, "PEM CA certificate: connect with TLS and trust this CA");
    cmd->add_flag("--json", c.json, "Machine-readable output: one JSON object per line");
    cmd->add_flag("--quiet", c.quiet, "No progress bars");
}

std::string Json(const google::protobuf::Message& m) {
    std::string out;
    google::protobuf::util::JsonPrintOptions o;
    o.preserve_proto_field_names = true;
    (void)google::protobuf::util::MessageToJsonString(m, &out, o);
    return out;
}

std::string Mib(int64_t bytes) { return StrCat(std::round(double(bytes) / 1048576.0 * 10) / 10, " MiB"); }

// Local validation before anything travels: the same checks the server runs.
Status ValidateLocally(const fs::path& dir) { return scene::ValidateCapture(dir, scene::CheckLevel::kDeep).status(); }

StatusOr<v1::Capture> Upload(client::ServiceClient& c, const ConnectArgs& a, const fs::path& dir) {
    GROOMLIGHT_RETURN_IF_ERROR(ValidateLocally(dir));
    bool tty = isatty(STDERR_FILENO) != 0 && !a.quiet && !a.json;
    int last_tenth = -1;
    auto cap = c.UploadCapture(dir, [&](const client::UploadProgress& p) {
        if (a.quiet || a.json || p.bytes_total == 0) return;
        int tenth = int(10 * p.bytes_done / std::max<int64_t>(1, p.bytes_total));
        if (!tty && tenth == last_tenth) return;
        last_tenth = tenth;
        double rate = p.elapsed_s > 0 ? double(p.bytes_done - p.bytes_skipped) / p.elapsed_s : 0;
        int kib_total = int(p.bytes_total / 1024);
        DrawBar(tty, "upload", int(p.bytes_done / 1024), std::max(1, kib_total),
                StrCat("KiB, ", p.files_done, "/", p.files_total, " files, ", Mib(int64_t(rate)), "/s, ",
                       Mib(p.bytes_skipped), " already there"),
                p.elapsed_s, rate > 0 ? double(p.bytes_total - p.bytes_done) / rate : 0);
    });
    if (!a.quiet && !a.json) std::cerr << "\n";
    return cap;
}

void PrintJob(const v1::Job& j, bool json) {
    if (json) {
        std::cout << Json(j) << "\n";
        return;
    }
    std::cout << j.name() << "  stage " << int(j.spec().stage()) << "  " << v1::State_Name(j.state()) << "  attempt "
              << j.attempt() << "/" << j.spec().max_attempts();
    if (j.has_progress())
        std::cout << "  " << j.progress().stage() << " " << j.progress().iteration() << "/"
                  << j.progress().total_iterations();
    if (j.has_latest_checkpoint()) std::cout << "  checkpoint @" << j.latest_checkpoint().iteration();
    if (!j.slurm_job_id().empty()) std::cout << "  slurm job " << j.slurm_job_id();
    if (j.has_error()) std::cout << "  error: " << j.error().message();
    std::cout << "\n";
}

// Watch to the end with a live bar; returns the exit code for the job's outcome.
int WatchToEnd(client::ServiceClient& c, const ConnectArgs& a, const std::string& name) {
    bool tty = isatty(STDERR_FILENO) != 0;
    std::string last_stage;
    int last_tenth = -1;
    auto job = c.Watch(name, [&](const v1::JobEvent& e) {
        if (a.json) {
            std::cout << Json(e) << "\n" << std::flush;
            return;
        }
        if (a.quiet) return;
        if (e.has_state_change()) {
            std::cerr << (tty && !last_stage.empty() ? "\n" : "") << name << ": "
                      << v1::State_Name(e.state_change().to()) << " (" << e.state_change().reason() << ")\n";
            last_stage.clear();
        } else if (e.has_progress()) {
            const v1::Progress& p = e.progress();
            int tenth = p.total_iterations() > 0 ? 10 * p.iteration() / p.total_iterations() : 0;
            if (p.stage() != last_stage) {
                if (tty && !last_stage.empty()) std::cerr << "\n";
                last_stage = p.stage();
                last_tenth = -1;
            }
            if (!tty && tenth == last_tenth) return;
            last_tenth = tenth;
            // Phases without a loss (stage 2's targets, its final evaluation) show none.
            std::string detail = p.loss() != 0 ? StrCat("loss ", p.loss()) : "";
            if (p.heldout_psnr_db() != 0)
                detail += StrCat(detail.empty() ? "" : ", ", HeldOutLabel(p.stage()), " ", Db(p.heldout_psnr_db()));
            DrawBar(tty, p.stage(), p.iteration(), p.total_iterations(), detail, p.elapsed_s(), p.eta_s());
        } else if (e.has_checkpoint() && !tty) {
            std::cerr << name << ": checkpoint at iteration " << e.checkpoint().iteration() << "\n";
        }
    });
    if (!job.ok()) return ReportError(job.status());
    if (!a.json) PrintJob(*job, false);
    return job->state() == v1::SUCCEEDED ? 0 : 1;
}

// What a Slurm executor gives the job; each flag set overrides FIT.json's "resources".
struct ResourceFlags {
    int nodes = 0, tasks = 0;
    std::string partition, time_limit;
};

// FIT.json (or {}) with the resource flags written into its "resources", checked as the server
// will check it.
StatusOr<std::string> ReadConfig(const std::string& path, const ResourceFlags& r) {
    std::string text = "{}";
    if (!path.empty()) {
        std::ifstream in(path);
        if (!in) return absl::NotFoundError(StrCat("--config '", path, "': cannot read"));
        std::stringstream ss;
        ss << in.rdbuf();
        text = ss.str();
    }
    const std::string source = path.empty() ? "the resource flags" : StrCat("--config ", path);
    pipeline::FitConfig check;  // errors here, before anything is sent
    GROOMLIGHT_RETURN_IF_ERROR(pipeline::ApplyFitConfigText(text, source, check));
    if (r.nodes == 0 && r.tasks == 0 && r.partition.empty() && r.time_limit.empty()) return path.empty() ? "" : text;
    nlohmann::json j = nlohmann::json::parse(text);
    nlohmann::json& res = j["resources"];
    if (r.nodes > 0) res["nodes"] = r.nodes;
    if (r.tasks > 0) res["tasks"] = r.tasks;
    if (!r.partition.empty()) res["partition"] = r.partition;
    if (!r.time_limit.empty()) res["time_limit"] = r.time_limit;
    text = j.dump();
    GROOMLIGHT_RETURN_IF_ERROR(pipeline::ApplyFitConfigText(text, "--nodes/--tasks/--partition/--time-limit", check));
    return text;
}

struct SubmitArgs {
    std::string capture, stage = "both", config, depends, request_id;
    int priority = 0, max_attempts = 0;
    bool validate_only = false;
    ResourceFlags resources;
};

// Stage 1, stage 2 or both (stage 2 depending on the stage-1 job); returns the jobs.
StatusOr<std::vector<v1::Job>> Submit(client::ServiceClient& c, const SubmitArgs& s) {
    if (s.stage != "1" && s.stage != "2" && s.stage != "both")
        return absl::InvalidArgumentError(StrCat("--stage '", s.stage, "': 1, 2 or both"));
    GROOMLIGHT_ASSIGN_OR_RETURN(std::string config, ReadConfig(s.config, s.resources));
    std::vector<v1::Job> out;
    v1::JobSpec spec;
    spec.set_capture(s.capture);
    spec.set_priority(s.priority);
    spec.set_max_attempts(s.max_attempts);
    spec.set_config_json(config);
    std::string depends = s.depends;
    if (s.stage != "2") {
        spec.set_stage(v1::STAGE_1);
        GROOMLIGHT_ASSIGN_OR_RETURN(
            v1::Job j, c.CreateJob(spec, s.request_id.empty() ? "" : s.request_id + "-1", s.validate_only));
        out.push_back(j);
        depends = j.name();
    }
    if (s.stage != "1") {
        if (depends.empty()) return absl::InvalidArgumentError("--stage 2 needs --depends JOB (its stage-1 job)");
        spec.set_stage(v1::STAGE_2);
        spec.add_depends_on(depends);
        if (s.validate_only && s.stage == "both") return out;  // its dependency does not exist yet
        GROOMLIGHT_ASSIGN_OR_RETURN(
            v1::Job j, c.CreateJob(spec, s.request_id.empty() ? "" : s.request_id + "-2", s.validate_only));
        out.push_back(j);
    }
    return out;
}

std::string NewRequestId() {
    std::ifstream in("/proc/sys/kernel/random/uuid");
    std::string id;
    std::getline(in, id);
    return id;
}

// The service commands share one set of connection flags and one client factory.
using ClientFactory = std::function<std::shared_ptr<client::ServiceClient>()>;

// groomlight upload DIR
void AddUploadCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                      const ClientFactory& client_of) {
    auto dir = std::make_shared<std::string>();
    CLI::App* cmd = app.add_subcommand("upload",
                                       "Validate a capture folder locally, upload the files the server lacks (resuming "
                                       "an interrupted upload) and create the capture; prints its name.");
    cmd->add_option("DIR", *dir, "Capture folder (capture.json and the files it names; truth/ and preview/ stay here)")
        ->required();
    AddConnectOptions(cmd, *conn);
    cmd->callback([=, &run] {
        run = [=] {
            auto c = client_of();
            auto cap = Upload(*c, *conn, *dir);
            if (!cap.ok()) return ReportError(cap.status());
            if (conn->json) std::cout << Json(*cap) << "\n";
            else std::cout << cap->name() << "  " << cap->file_count() << " files, " << Mib(cap->total_bytes()) << "\n";
            return 0;
        };
    });
}

// groomlight submit CAPTURE
void AddSubmitCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                      const ClientFactory& client_of) {
    auto s = std::make_shared<SubmitArgs>();
    CLI::App* cmd =
        app.add_subcommand("submit", "Queue fits of an uploaded capture: stage 1, stage 2 (on a stage-1 job) or both.");
    cmd->add_option("CAPTURE", s->capture, "Capture name (captures/...) from `groomlight upload`")->required();
    cmd->add_option("--stage", s->stage, "1, 2 or both")
        ->check(CLI::IsMember({"1", "2", "both"}))
        ->capture_default_str();
    cmd->add_option("--config", s->config, "FIT.json, as for `groomlight fit --config`");
    cmd->add_option("--depends", s->depends, "The stage-1 job of a --stage 2 job");
    cmd->add_option("--priority", s->priority, "Higher runs first")->capture_default_str();
    cmd->add_option("--max-attempts", s->max_attempts, "Attempts before the job fails (0 = the server's default)");
    cmd->add_option("--request-id", s->request_id, "Idempotency key: repeating the submit returns the same jobs");
    cmd->add_flag("--validate-only", s->validate_only, "Check the request without queueing anything");
    const char* on_slurm = " (a daemon with --executor slurm; overrides FIT.json's resources)";
    cmd->add_option("--nodes", s->resources.nodes, StrCat("Nodes of the job's Slurm allocation", on_slurm))
        ->check(CLI::Range(1, 4096));
    cmd->add_option("--tasks", s->resources.tasks, StrCat("MPI ranks of the fit, over its nodes", on_slurm))
        ->check(CLI::Range(1, 65536));
    cmd->add_option("--partition", s->resources.partition, StrCat("Slurm partition", on_slurm));
    cmd->add_option("--time-limit", s->resources.time_limit,
                    StrCat("Slurm time limit (MINUTES, H:MM:SS or D-HH:MM:SS); an attempt past it resumes from its "
                           "checkpoint in the next",
                           on_slurm));
    AddConnectOptions(cmd, *conn);
    cmd->callback([=, &run] {
        run = [=] {
            auto c = client_of();
            auto jobs = Submit(*c, *s);
            if (!jobs.ok()) return ReportError(jobs.status());
            for (const auto& j : *jobs) PrintJob(j, conn->json);
            return 0;
        };
    });
}

// groomlight watch JOB
void AddWatchCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                     const ClientFactory& client_of) {
    auto name = std::make_shared<std::string>();
    CLI::App* cmd = app.add_subcommand("watch",
                                       "Follow a job live (stage, iteration, loss, held-out PSNR, ETA) until it ends; "
                                       "reconnects on a dropped stream without missing events.");
    cmd->add_option("JOB", *name, "Job name (jobs/N)")->required();
    AddConnectOptions(cmd, *conn);
    cmd->callback([=, &run] {
        run = [=] {
            auto c = client_of();
            return WatchToEnd(*c, *conn, *name);
        };
    });
}

// groomlight cancel, pause, resume and retry JOB
void AddControlCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                       const ClientFactory& client_of) {
    for (const char* op : {"cancel", "pause", "resume", "retry"}) {
        auto name = std::make_shared<std::string>();
        std::string help = std::string(op) == "cancel" ? "Cancel a job (any unfinished state; idempotent)"
            : std::string(op) == "pause"               ? "Pause a job: it stops at a checkpoint and releases its worker"
            : std::string(op) == "resume"              ? "Queue a paused job again; it continues from its checkpoint"
                                          : "Queue a failed or cancelled job again, from its last checkpoint";
        CLI::App* cmd = app.add_subcommand(op, help);
        cmd->add_option("JOB", *name, "Job name (jobs/N)")->required();
        AddConnectOptions(cmd, *conn);
        std::string o = op;
        cmd->callback([=, &run] {
            run = [=] {
                auto c = client_of();
                auto j = c->Control(o, *name);
                if (!j.ok()) return ReportError(j.status());
                PrintJob(*j, conn->json);
                return 0;
            };
        });
    }
}

// `PARENT delete NAME` through one client call: "deleted NAME", or {"deleted": NAME} with --json.
void AddDeleteCommand(CLI::App& parent, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                      const ClientFactory& client_of, const std::string& help, const std::string& positional,
                      const std::string& positional_help, Status (client::ServiceClient::*remove)(const std::string&)) {
    auto name = std::make_shared<std::string>();
    CLI::App* del = parent.add_subcommand("delete", help);
    del->add_option(positional, *name, positional_help)->required();
    AddConnectOptions(del, *conn);
    del->callback([=, &run] {
        run = [=] {
            Status s = (client_of().get()->*remove)(*name);
            if (!s.ok()) return ReportError(s);
            if (conn->json) PrintJsonLine({{"deleted", *name}});
            else std::cout << "deleted " << *name << "\n";
            return 0;
        };
    });
}

// groomlight captures list | delete NAME
void AddCapturesCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                        const ClientFactory& client_of) {
    CLI::App* captures = app.add_subcommand("captures", "List or delete your captures on the server");
    captures->require_subcommand(1);
    CLI::App* list = captures->add_subcommand("list", "Your captures: name, files, bytes, labels");
    AddConnectOptions(list, *conn);
    list->callback([=, &run] {
        run = [=] {
            auto c = client_of();
            std::string token;
            do {
                auto page = c->ListCaptures(100, token);
                if (!page.ok()) return ReportError(page.status());
                for (const v1::Capture& cap : page->captures()) {
                    if (conn->json) std::cout << Json(cap) << "\n";
                    else
                        std::cout << cap.name() << "  " << cap.file_count() << " files  " << cap.total_bytes()
                                  << " bytes\n";
                }
                token = page->next_page_token();
            } while (!token.empty());
            return 0;
        };
    });
    AddDeleteCommand(*captures, run, conn, client_of,
                     "Delete a capture (refused while an unfinished job uses it); its blobs stay for other captures",
                     "CAPTURE", "Capture name (captures/HASH)", &client::ServiceClient::DeleteCapture);
}

// groomlight jobs list (and jobs cancel|pause|resume|retry JOB, as the top-level commands)
void AddJobsCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                    const ClientFactory& client_of) {
    CLI::App* jobs = app.add_subcommand("jobs", "List and control jobs");
    jobs->require_subcommand(1);
    AddControlCommand(*jobs, run, conn, client_of);
    AddDeleteCommand(*jobs, run, conn, client_of,
                     "Delete a finished job (succeeded, failed or cancelled) that no unfinished job depends on: its "
                     "record, events and logs go now, its bundle and checkpoints at the next garbage collection "
                     "(groomlight gc)",
                     "JOB", "Job name (jobs/N)", &client::ServiceClient::DeleteJob);
    auto state = std::make_shared<std::string>();
    CLI::App* cmd = jobs->add_subcommand("list", "Your jobs, oldest first");
    cmd->add_option("--state", *state, "Only jobs in this state")
        ->check(CLI::IsMember({"QUEUED", "WAITING_DEPENDENCY", "RUNNING", "PAUSING", "PAUSED", "CANCELLING",
                               "SUCCEEDED", "FAILED", "CANCELLED"}));
    AddConnectOptions(cmd, *conn);
    cmd->callback([=, &run] {
        run = [=] {
            v1::State st = v1::STATE_UNSPECIFIED;
            if (!state->empty() && !v1::State_Parse(*state, &st))
                return ReportError(absl::InvalidArgumentError(StrCat("--state '", *state, "': not a job state")));
            auto c = client_of();
            std::string token;
            do {
                auto page = c->ListJobs(100, token, st);
                if (!page.ok()) return ReportError(page.status());
                for (const auto& j : page->jobs()) PrintJob(j, conn->json);
                token = page->next_page_token();
            } while (!token.empty());
            return 0;
        };
    });
}

// groomlight gc [--dry-run]
void AddGcCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                  const ClientFactory& client_of) {
    auto dry_run = std::make_shared<bool>(false);
    CLI::App* cmd = app.add_subcommand(
        "gc",
        "Collect the server's garbage now: blobs that no capture and no job of anyone references and that were "
        "untouched for the daemon's --blob-gc-min-age-s, and the folders of deleted captures. Nothing in use goes.");
    cmd->add_flag("--dry-run", *dry_run, "Count what would go; remove nothing");
    AddConnectOptions(cmd, *conn);
    cmd->callback([=, &run] {
        run = [=] {
            auto r = client_of()->CollectGarbage(*dry_run);
            if (!r.ok()) return ReportError(r.status());
            if (conn->json) std::cout << Json(*r) << "\n";
            else
                std::cout << (r->dry_run() ? "would remove " : "removed ") << r->blobs_removed() << " blobs ("
                          << r->bytes_removed() << " bytes) and " << r->capture_folders_removed()
                          << " capture folders; kept " << r->blobs_kept() << " blobs (referenced, or touched in the "
                          << "last " << r->min_age_s() << " s)\n";
            return 0;
        };
    });
}

// groomlight logs JOB
void AddLogsCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                    const ClientFactory& client_of) {
    auto name = std::make_shared<std::string>();
    auto attempt = std::make_shared<int>(0);
    auto follow = std::make_shared<bool>(false);
    CLI::App* cmd = app.add_subcommand("logs", "Print a job attempt's log");
    cmd->add_option("JOB", *name, "Job name (jobs/N)")->required();
    cmd->add_option("--attempt", *attempt, "Attempt (default: the current one)");
    cmd->add_flag("--follow,-f", *follow, "Keep printing until the attempt ends");
    AddConnectOptions(cmd, *conn);
    cmd->callback([=, &run] {
        run = [=] {
            auto c = client_of();
            // --json: one {"log": TEXT} object per chunk received.
            const bool json = conn->json;
            Status s = c->Logs(*name, *attempt, *follow, [json](const std::string& d) {
                if (json)
                    std::cout << nlohmann::json{{"log", d}}.dump(-1, ' ', false,
                                                                 nlohmann::json::error_handler_t::replace)
                              << "\n";
                else std::cout << d;
                std::cout << std::flush;
            });
            return s.ok() ? 0 : ReportError(s);
        };
    });
}

// groomlight download JOB -o DIR
void AddDownloadCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                        const ClientFactory& client_of) {
    auto name = std::make_shared<std::string>();
    auto out = std::make_shared<std::string>();
    CLI::App* cmd = app.add_subcommand("download", "Download a finished job's asset bundle, verifying every digest");
    cmd->add_option("JOB", *name, "Job name (jobs/N)")->required();
    cmd->add_option("-o,--out", *out, "Folder to write the bundle into")->required();
    AddConnectOptions(cmd, *conn);
    cmd->callback([=, &run] {
        run = [=] {
            auto c = client_of();
            auto j = c->GetJob(*name);
            if (!j.ok()) return ReportError(j.status());
            Status s = c->Download(*j, *out);
            if (!s.ok()) return ReportError(s);
            if (conn->json) {
                nlohmann::json files = nlohmann::json::array();
                for (const v1::Artifact& art : j->artifacts())
                    files.push_back({{"path", art.path()},
                                     {"sha256", art.digest().hash()},
                                     {"size_bytes", art.digest().size_bytes()}});
                std::cout << nlohmann::json{{"job", j->name()}, {"out", *out}, {"verified", true}, {"files", files}}
                                 .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)
                          << "\n";
                return 0;
            }
            std::cout << *out << ": " << j->artifacts_size() << " files from " << j->name() << " (digests verified)\n";
            return 0;
        };
    });
}

// After `run`: the bundle's held-out quality, labelled with what it measures, and what to try.
void PrintRunSummary(const std::string& capture_dir, const std::string& out) {
    std::ifstream in(std::filesystem::path(out) / "appearance.json");
    const nlohmann::json a = nlohmann::json::parse(in, nullptr, false);
    if (a.is_discarded() || !a.is_object()) return;
    const nlohmann::json metrics = a.value("metrics", nlohmann::json::object());
    std::cout << "held-out quality (linear PSNR in the hair masks, on the test frames: cameras or lights the fit "
                 "never saw)\n";
    if (metrics.contains("stage1_heldout_psnr_db"))
        std::cout << "  stage 1            " << Db(metrics.value("stage1_heldout_psnr_db", 0.0)) << "\n";
    if (a.contains("residual") && a["residual"].is_object()) {
        const nlohmann::json& r = a["residual"];
        if (r.value("dropped", false))
            std::cout << "  stage 2 residual   dropped: " << r.value("reason", std::string("it gained nothing"))
                      << "\n";
        else if (r.contains("metrics") && r["metrics"].is_object())
            std::cout << "  stage 1 + residual " << Db(r["metrics"].value("heldout_psnr_db", 0.0)) << "\n";
    }
    const std::string& cd = capture_dir;
    const std::string& o = out;
    std::cout << "next:\n"
              << "  groomlight report --capture " << cd << " --assets " << o << " -o " << o
              << "_report    one HTML page: scores, contact sheet, curves, model choices\n"
              << "  groomlight eval --capture " << cd << " --assets " << o
              << "    every score per frame, beside the noise floors\n"
              << "  groomlight render --capture " << cd << " --assets " << o
              << " --light 0.9 2.0 1.0 -o relit.exr --png relit.png    a light the capture never had\n"
              << "  groomlight render --capture " << cd << " --assets " << o
              << " --env SKY.exr -o env.exr --png env.png    an environment map\n"
              << "  groomlight edit --assets " << o
              << " -o edited --rgb 0.55 0.35 0.2    another colour, a new bundle\n";
}

// groomlight run DIR -o OUT: upload, submit, watch, download
void AddRunCommand(CLI::App& app, Runner& run, const std::shared_ptr<ConnectArgs>& conn,
                   const ClientFactory& client_of) {
    auto dir = std::make_shared<std::string>();
    auto out = std::make_shared<std::string>();
    auto s = std::make_shared<SubmitArgs>();
    CLI::App* cmd =
        app.add_subcommand("run",
                           "Upload a capture, fit it on the server (stage 1, then stage 2), watch both live "
                           "and download the asset bundle: all in one go.");
    cmd->add_option("DIR", *dir, "Capture folder")->required();
    cmd->add_option("-o,--out", *out, "Folder for the asset bundle")->required();
    cmd->add_option("--stage", s->stage, "1, 2 or both")
        ->check(CLI::IsMember({"1", "2", "both"}))
        ->capture_default_str();
    cmd->add_option("--config", s->config, "FIT.json, as for `groomlight fit --config`");
    cmd->add_option("--priority", s->priority, "Higher runs first")->capture_default_str();
    AddConnectOptions(cmd, *conn);
    cmd->callback([=, &run] {
        run = [=] {
            if (s->stage == "2")
                return ReportError(
                    absl::InvalidArgumentError("run: --stage 1 or both (stage 2 needs a stage-1 job: use submit)"));
            auto c = client_of();
            auto cap = Upload(*c, *conn, *dir);
            if (!cap.ok()) return ReportError(cap.status());
            if (!conn->json)
                std::cout << "uploaded " << cap->name() << " (" << cap->file_count() << " files, "
                          << Mib(cap->total_bytes()) << ")\n";
            SubmitArgs sub = *s;
            sub.capture = cap->name();
            sub.request_id = NewRequestId();
            auto jobs = Submit(*c, sub);
            if (!jobs.ok()) return ReportError(jobs.status());
            for (const auto& j : *jobs) {
                int rc = WatchToEnd(*c, *conn, j.name());
                if (rc != 0) return rc;
            }
            auto last = c->GetJob(jobs->back().name());
            if (!last.ok()) return ReportError(last.status());
            Status d = c->Download(*last, *out);
            if (!d.ok()) return ReportError(d);
            if (conn->json) {  // --json: the final job, as JSON, and nothing else
                std::cout << Json(*last) << "\n";
                return 0;
            }
            std::cout << "assets   " << *out << " (" << last->artifacts_size() << " files from " << last->name()
                      << ", digests verified)\n";
            PrintRunSummary(*dir, *out);
            return 0;
        };
    });
}

}  // namespace

void AddServiceCommands(CLI::App& app, Runner& run) {
    auto conn = std::make_shared<ConnectArgs>();
    ClientFactory client_of = [conn] { return std::make_shared<client::ServiceClient>(conn->Options()); };
    AddUploadCommand(app, run, conn, client_of);
    AddSubmitCommand(app, run, conn, client_of);
    AddWatchCommand(app, run, conn, client_of);
    AddCapturesCommand(app, run, conn, client_of);
    AddJobsCommand(app, run, conn, client_of);
    AddControlCommand(app, run, conn, client_of);
    AddLogsCommand(app, run, conn, client_of);
    AddGcCommand(app, run, conn, client_of);
    AddDownloadCommand(app, run, conn, client_of);
    AddRunCommand(app, run, conn, client_of);
}

}  // namespace groomlight::cli
