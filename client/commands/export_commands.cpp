// groomlight export pbrt: the fitted stage-1 appearance on the capture's strands as a pbrt-v4
// scene, with the absorption and rotation volumes beside it as EXR files.
#include <filesystem>
#include <iostream>

#include "client/commands/commands.h"
#include "core/apply/groom_transfer.h"
#include "core/base/strings.h"
#include "core/capture/manifest.h"
#include "core/evaluation/fitted_bundle.h"
#include "core/bundle/asset_bundle.h"
#include "core/stage1/stage1_fit.h"
#include "core/geometry/scalp_map.h"
#include "core/pbrt/pbrt_export.h"

namespace groomlight::cli {
namespace {

namespace fs = std::filesystem;

struct ExportArgs {
    std::string assets, capture, out, camera_id;
    int materials = 8, spp = 64, max_depth = 8;
    bool volumes = true, json = false;
};

int RunExportPbrt(const ExportArgs& a) {
    auto groom = scene::LoadCaptureGroom(a.capture);
    if (!groom.ok()) return ReportError(groom.status());
    auto assets = bundle::ReadBundle(a.assets);
    if (!assets.ok()) return ReportError(assets.status());
    const capture::Capture* cap = &groom->capture;
    const scene::CaptureScene* scene = &groom->scene;
    // The volumes are looked up by the scalp map of the capture's groom, as in the fit.
    auto material_or = evaluation::BundleMaterial(*assets, *groom);
    if (!material_or.ok()) return ReportError(material_or.status());
    const render::HairMaterial& material = *material_or;

    pbrt::PbrtSceneInput in;
    in.strands = &scene->strands;
    in.radius = cap->hair.radius;
    in.basis = scene->scene->basis();
    in.material = &material;
    in.head = scene->head ? &*scene->head : nullptr;
    in.head_albedo = stage1::HeadAlbedoFor(*cap, assets->stage1);
    if (scene->head_texture) in.head_albedo_texture = fs::absolute(cap->Resolve(cap->head->albedo_texture)).string();
    in.spp = a.spp;
    in.max_depth = a.max_depth;
    in.image = fs::path(a.out).stem().string() + ".exr";
    const capture::Camera* camera = cap->cameras.empty() ? nullptr : &cap->cameras.front();
    if (!a.camera_id.empty()) {
        camera = nullptr;
        for (const capture::Camera& c : cap->cameras)
            if (c.id == a.camera_id) camera = &c;
        if (!camera)
            return ReportError(absl::NotFoundError(StrCat("--camera: no camera '", a.camera_id, "' in ", a.capture)));
    }
    if (camera) {
        if (camera->has_distortion())
            std::cerr << "warning: camera '" << camera->id
                      << "' has lens distortion, which pbrt's perspective camera does not model\n";
        in.camera = *camera;
        // A key light near the camera: the capture's lights are one at a time.
        in.lights.push_back({"key", camera->Position() + Vec3d(0, 0.3, 0), Vec3d(1, 1, 1)});
    }
    if (!fs::path(a.out).parent_path().empty()) fs::create_directories(fs::path(a.out).parent_path());
    auto report = pbrt::WritePbrtScene(a.out, in, a.materials);
    if (!report.ok()) return ReportError(report.status());
    nlohmann::json written = {a.out};
    if (!a.json)
        std::cout << "wrote " << a.out << ": " << report->strands << " strands (" << report->control_points
                  << " control points), " << report->materials
                  << " hair materials; the largest relative difference of a strand's absorption from its "
                  << "material's is " << report->max_sigma_a_error << "\n";
    if (a.volumes) {
        fs::path dir = fs::path(a.out).parent_path();
        for (const char* name : {bundle::kSigmaFile, bundle::kRotationFile}) {
            fs::path from = fs::path(a.assets) / name, to = dir / (fs::path(a.out).stem().string() + "_" + name);
            std::error_code ec;
            fs::copy_file(from, to, fs::copy_options::overwrite_existing, ec);
            if (ec)
                return ReportError(absl::NotFoundError(
                    StrCat("cannot copy '", from.string(), "' to '", to.string(), "': ", ec.message())));
            written.push_back(to.string());
            if (!a.json) std::cout << "wrote " << to.string() << "\n";
        }
    }
    if (a.json)
        PrintJsonLine({{"files", written},
                       {"strands", report->strands},
                       {"control_points", report->control_points},
                       {"materials", report->materials},
                       {"max_sigma_a_error", report->max_sigma_a_error}});
    return 0;
}

}  // namespace

void AddExportCommands(CLI::App& app, Runner& run) {
    CLI::App* e = app.add_subcommand("export", "Take a fitted appearance into another renderer");
    e->require_subcommand(1);
    auto a = std::make_shared<ExportArgs>();
    CLI::App* p = e->add_subcommand(
        "pbrt",
        "Write a pbrt-v4 scene: the capture's strands as cubic Bezier cylinder curves with the fitted hair material "
        "(per-strand absorption grouped into at most --materials materials), the head, one capture camera and a key "
        "light; the absorption and rotation volumes are copied beside it as EXR (OUT_sigma_a.exr, OUT_rotation.exr; "
        "the bundle's appearance.json gives their size). Rotation correctives and the stage-2 residual have no pbrt "
        "counterpart and are not in the scene.");
    p->add_option("--assets", a->assets, "Fitted asset bundle (groomlight fit -o DIR)")->required();
    p->add_option("--capture", a->capture, "The capture it was fitted on (strands, head, cameras)")->required();
    p->add_option("-o,--out", a->out, "Scene file to write (.pbrt)")->required();
    p->add_option("--materials", a->materials, "At most this many hair materials")
        ->check(CLI::Range(1, 4096))
        ->capture_default_str();
    p->add_option("--camera", a->camera_id, "Camera id in the capture (default: its first)");
    p->add_option("--spp", a->spp, "pbrt's samples per pixel")->check(CLI::Range(1, 1 << 20))->capture_default_str();
    p->add_option("--max-depth", a->max_depth, "pbrt's maximum path depth")
        ->check(CLI::Range(1, 1024))
        ->capture_default_str();
    p->add_flag("!--no-volumes", a->volumes, "Do not copy the volume EXRs");
    p->add_flag("--json", a->json, "Print one JSON line (the files written and the scene's figures) instead of text");
    p->callback([a, &run] { run = [a] { return RunExportPbrt(*a); }; });
}

}  // namespace groomlight::cli
