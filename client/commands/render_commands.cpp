// groomlight render: path-trace a strand file (or a capture's strands and head).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <iostream>
#include <mutex>

#include "client/commands/commands.h"
#include "core/base/strings.h"
#include "core/bsdf/chiang_hair.h"
#include "core/capture/manifest.h"
#include "core/fit/appearance_assets.h"
#include "core/geometry/scalp_map.h"
#include "core/geometry/strand_io.h"
#include "core/render/path_tracer.h"
#include "core/stage2/residual_render.h"
#include "core/stage2/stage2_fit.h"

namespace groomlight::cli {
namespace {

struct RenderArgs {
    std::string strands, head, capture, camera_id, out_exr, out_png, env, basis = "linear", assets;
    std::vector<double> eye, target, up{0, 1, 0}, light_pos, light_intensity{1, 1, 1}, sigma_a, color;
    double fov = 30, scale = 1, radius = 4e-5, env_rotation = 0, env_scale = 1;
    double eumelanin = 1.3, pheomelanin = 0, beta_m = 0.3, beta_n = 0.3, alpha = 2, eta = 1.55;
    int width = 256, height = 256, spp = 16, bounces = 8, rr_depth = 5;
    uint64_t seed = 1;
    size_t subsample = 0;
    bool quiet = false, no_residual = false;
};

Vec3d ToVec(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

int RunRender(const RenderArgs& a) {
    // Geometry: a capture's strands and head, or files given directly.
    geometry::StrandSet strands;
    std::optional<geometry::HeadMesh> head;
    std::optional<capture::Capture> cap;
    double radius = a.radius;
    if (!a.capture.empty()) {
        auto loaded = capture::LoadCapture(a.capture);
        if (!loaded.ok()) return ReportError(loaded.status());
        cap = std::move(*loaded);
        auto s = geometry::ReadStrands(cap->Resolve(cap->hair.strands));
        if (!s.ok()) return ReportError(s.status());
        strands = std::move(*s);
        strands.scale_to_meters = cap->hair.scale_to_meters;
        radius = cap->hair.radius;
        if (cap->head) {
            auto h = geometry::ReadHeadMesh(cap->Resolve(cap->head->mesh));
            if (!h.ok()) return ReportError(h.status());
            head = std::move(*h);
            head->Scale(float(cap->head->scale_to_meters));
        }
    } else {
        if (a.strands.empty()) return ReportError(absl::InvalidArgumentError("give --strands FILE or --capture DIR"));
        auto s = geometry::ReadStrands(a.strands);
        if (!s.ok()) return ReportError(s.status());
        strands = std::move(*s);
        strands.scale_to_meters = a.scale;
        if (!a.head.empty()) {
            auto h = geometry::ReadHeadMesh(a.head);
            if (!h.ok()) return ReportError(h.status());
            head = std::move(*h);
            head->Scale(float(a.scale));
        }
    }
    geometry::ConvertToMeters(strands);
    // Fitted assets: the volumes are looked up by the scalp map of the full groom (as in the fit).
    std::optional<fit::Stage1Assets> assets;
    std::optional<stage2::Stage2Assets> residual;
    std::vector<Vec3f> point_uvw;
    if (!a.assets.empty()) {
        auto read = fit::ReadStage1Assets(a.assets);
        if (!read.ok()) return ReportError(read.status());
        assets = std::move(*read);
        if (!a.no_residual) {
            auto r = stage2::ReadStage2Assets(a.assets);
            if (r.ok()) residual = std::move(*r);
            else if (!absl::IsNotFound(r.status())) return ReportError(r.status());
        }
        auto map = geometry::ScalpMap::Build(strands, head ? &*head : nullptr);
        if (!map.ok()) return ReportError(map.status());
        point_uvw = map->MapPoints(strands);
    }
    if (a.subsample) {
        std::vector<uint32_t> chosen;
        geometry::StrandSet full = strands;
        strands = geometry::SubsampleStrands(full, a.subsample, a.seed, &chosen);
        if (!point_uvw.empty()) {
            std::vector<Vec3f> kept;
            for (uint32_t s : chosen)
                for (uint32_t p = full.offsets[s]; p < full.offsets[s + 1]; ++p) kept.push_back(point_uvw[p]);
            point_uvw = std::move(kept);
        }
    }

    render::SceneOptions scene_options;
    scene_options.default_radius = float(radius);
    scene_options.basis = a.basis == "bspline" ? render::CurveBasis::kBSpline : render::CurveBasis::kLinear;
    auto scene = render::HairScene::Create(strands, head ? &*head : nullptr, scene_options);
    if (!scene.ok()) return ReportError(scene.status());

    // Camera: from the capture by id, or look-at flags (default: framing the hair's bounds).
    capture::Camera camera;
    if (cap && !a.camera_id.empty()) {
        auto it = std::find_if(cap->cameras.begin(), cap->cameras.end(), [&](const auto& c) { return c.id == a.camera_id; });
        if (it == cap->cameras.end()) return ReportError(absl::NotFoundError(StrCat("--camera: no camera '", a.camera_id, "' in the capture")));
        camera = *it;
    } else {
        Vec3d lo((*scene)->bounds_min()), hi((*scene)->bounds_max());
        Vec3d centre = (lo + hi) * 0.5;
        double extent = Length(hi - lo);
        Vec3d target = a.target.empty() ? centre : ToVec(a.target);
        Vec3d eye = a.eye.empty() ? centre + Vec3d(0, 0, 1.2 * extent / std::tan(a.fov * M_PI / 360.0)) * 0.5 : ToVec(a.eye);
        camera = capture::Camera::LookAt("cli", a.width, a.height, eye, target, ToVec(a.up), a.fov);
    }

    // Lights.
    render::Lighting lighting;
    std::optional<render::Environment> env;
    if (!a.env.empty()) {
        auto e = render::Environment::Load(a.env, float(a.env_rotation), float(a.env_scale));
        if (!e.ok()) return ReportError(e.status());
        env = std::move(*e);
        lighting.environment = &*env;
    }
    if (!a.light_pos.empty()) {
        lighting.point_lights.push_back({"cli", ToVec(a.light_pos), ToVec(a.light_intensity)});
    } else if (!env) {
        Vec3d at = camera.Position() + Vec3d(0, 0.3, 0);  // a default key light near the camera
        lighting.point_lights.push_back({"default", at, ToVec(a.light_intensity)});
    }

    // Material.
    render::HairMaterial material;
    bsdf::Rgb<double> sa = bsdf::SigmaAFromConcentration(a.eumelanin, a.pheomelanin);
    if (!a.color.empty()) sa = bsdf::SigmaAFromReflectance(bsdf::Rgb<double>(a.color[0], a.color[1], a.color[2]), a.beta_n);
    if (!a.sigma_a.empty()) sa = {a.sigma_a[0], a.sigma_a[1], a.sigma_a[2]};
    material.sigma_a = Vec3f(sa);
    material.beta_m = float(a.beta_m);
    material.beta_n = float(a.beta_n);
    material.alpha_degrees = float(a.alpha);
    material.eta = float(a.eta);
    if (assets) material = assets->params.ToMaterial(point_uvw);

    render::RenderSettings settings;
    settings.spp = a.spp;
    settings.max_bounces = a.bounces;
    settings.rr_depth = a.rr_depth;
    settings.seed = a.seed;
    render::RenderControl control;
    std::mutex print;
    auto start = std::chrono::steady_clock::now();
    if (!a.quiet) {
        bool tty = isatty(STDERR_FILENO) != 0;
        control.progress = [&, tty](int done, int total) {
            std::lock_guard<std::mutex> lock(print);
            static int last_percent = -1;
            int percent = 100 * done / total;
            if (percent == last_percent) return;  // one line update per percent
            if (!tty && percent % 10 != 0 && done != total) return;  // a log file gets tenths
            last_percent = percent;
            double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            double eta_s = done > 0 ? el * (total - done) / done : 0;
            int bar = 30 * done / total;
            std::cerr << (tty ? "\r" : "") << "render [" << std::string(size_t(bar), '#') << std::string(size_t(30 - bar), ' ')
                      << "] " << done << "/" << total << " rows, " << int(el) << " s, ETA " << int(eta_s) << " s   "
                      << (tty ? "" : "\n") << std::flush;
        };
    }
    render::RenderStats stats;
    auto image = render::RenderImage(**scene, material, camera, lighting, settings, &stats, control);
    if (!a.quiet) std::cerr << "\n";
    if (!image.ok()) return ReportError(image.status());
    if (residual) {
        // Stage 2: the residual raster (shadowed like the fit) on top of the path-traced image.
        stage2::ResidualLighting rl;
        rl.point_lights = lighting.point_lights;
        rl.environment = lighting.environment;
        auto res = stage2::RenderResidual(residual->model, strands, radius, camera, rl, scene->get());
        if (!res.ok()) return ReportError(res.status());
        stage2::AddResidual(*image, *res);
    }
    Status s = capture::WriteExr(a.out_exr, *image, /*half=*/false);
    if (!s.ok()) return ReportError(s);
    if (!a.out_png.empty()) {
        // The PNG is for looking at: RGB only (alpha, hair coverage, stays in the EXR).
        capture::Image rgb(image->width, image->height, 3);
        for (size_t i = 0, n = size_t(image->width) * image->height; i < n; ++i)
            for (size_t c = 0; c < 3; ++c) rgb.pixels[3 * i + c] = image->pixels[4 * i + c];
        s = capture::WritePng(a.out_png, rgb);
        if (!s.ok()) return ReportError(s);
    }
    std::cout << "rendered " << camera.width << "x" << camera.height << " at " << a.spp << " spp, " << a.bounces
              << " bounces, " << strands.num_strands() << " strands in " << stats.seconds << " s ("
              << stats.total_rays() / std::max(1e-9, stats.seconds) / 1e6 << " Mrays/s); wrote " << a.out_exr
              << (a.out_png.empty() ? "" : " and " + a.out_png)
              << (residual ? " (stage 1 + residual)" : assets ? " (stage 1 only)" : "") << "\n";
    if (stats.nonfinite_samples) std::cout << "warning: " << stats.nonfinite_samples << " non-finite samples zeroed\n";
    return 0;
}

}  // namespace

void AddRenderCommands(CLI::App& app, Runner& run) {
    auto a = std::make_shared<RenderArgs>();
    CLI::App* r = app.add_subcommand("render", "Path-trace hair with the Chiang BSDF under a point light or an "
                                     "environment map; writes a linear EXR with alpha (and optionally an sRGB PNG)");
    auto* geo = r->add_option_group("geometry", "what to render");
    geo->add_option("--strands", a->strands, "Strand file (.hair, .data, .tfx, .ply)");
    geo->add_option("--head", a->head, "Head mesh (.obj, .ply), a diffuse occluder");
    geo->add_option("--scale", a->scale, "Metres per file unit for --strands/--head")->capture_default_str();
    geo->add_option("--capture", a->capture, "Capture directory: its strands, head and cameras");
    geo->add_option("--subsample", a->subsample, "Render only this many strands (chosen from --seed)");
    geo->add_option("--radius", a->radius, "Fibre radius in metres when the file has none")->capture_default_str();
    geo->add_option("--basis", a->basis, "Curve basis: linear or bspline")->check(CLI::IsMember({"linear", "bspline"}))->capture_default_str();
    auto* cam = r->add_option_group("camera", "capture camera or look-at");
    cam->add_option("--camera", a->camera_id, "Camera id in --capture");
    cam->add_option("--eye", a->eye, "Camera position x y z (default: in front of the hair, +z)")->expected(3);
    cam->add_option("--target", a->target, "Look-at point x y z (default: centre of the hair)")->expected(3);
    cam->add_option("--up", a->up, "Up vector")->expected(3)->capture_default_str();
    cam->add_option("--fov", a->fov, "Vertical field of view, degrees")->capture_default_str();
    cam->add_option("--width", a->width, "Image width")->check(CLI::Range(1, 16384))->capture_default_str();
    cam->add_option("--height", a->height, "Image height")->check(CLI::Range(1, 16384))->capture_default_str();
    auto* light = r->add_option_group("lighting", "point light and/or environment");
    light->add_option("--light", a->light_pos, "Point light position x y z (default: above the camera)")->expected(3);
    light->add_option("--light-intensity", a->light_intensity, "Radiant intensity RGB (W/sr)")->expected(3)->capture_default_str();
    light->add_option("--env", a->env, "Lat-long environment map (.exr, .hdr)");
    light->add_option("--env-rotation", a->env_rotation, "Rotate the environment about +y, degrees");
    light->add_option("--env-scale", a->env_scale, "Multiply the environment")->capture_default_str();
    auto* mat = r->add_option_group("material", "Chiang hair parameters");
    mat->add_option("--sigma-a", a->sigma_a, "Absorption RGB per unit radius (overrides melanin and colour)")->expected(3);
    mat->add_option("--color", a->color, "Target reflectance RGB in (0,1] (overrides melanin)")->expected(3);
    mat->add_option("--eumelanin", a->eumelanin, "Eumelanin concentration")->capture_default_str();
    mat->add_option("--pheomelanin", a->pheomelanin, "Pheomelanin concentration")->capture_default_str();
    mat->add_option("--beta-m", a->beta_m, "Longitudinal roughness [0.01, 1]")->capture_default_str();
    mat->add_option("--beta-n", a->beta_n, "Azimuthal roughness [0.01, 1]")->capture_default_str();
    mat->add_option("--alpha", a->alpha, "Cuticle tilt, degrees")->capture_default_str();
    mat->add_option("--eta", a->eta, "Index of refraction (>= 1)")->capture_default_str();
    mat->add_option("--assets", a->assets,
                    "Fitted appearance bundle (groomlight fit -o DIR): global parameters, absorption volume and "
                    "rotation correctives replace the material flags; the stage-2 residual is added when the bundle has one");
    mat->add_flag("--no-residual", a->no_residual, "With --assets: render stage 1 only (no stage-2 residual)");
    auto* q = r->add_option_group("quality", "sampling");
    q->add_option("--spp", a->spp, "Samples per pixel")->check(CLI::Range(1, 1 << 20))->capture_default_str();
    q->add_option("--bounces", a->bounces, "Maximum scattering events (1 = direct only)")->check(CLI::Range(1, 1024))->capture_default_str();
    q->add_option("--rr-depth", a->rr_depth, "Russian roulette from this bounce on")->capture_default_str();
    q->add_option("--seed", a->seed, "Random seed (same seed, same image)")->capture_default_str();
    r->add_option("-o,--out", a->out_exr, "Output EXR (linear RGBA, float)")->required();
    r->add_option("--png", a->out_png, "Also write an sRGB PNG");
    r->add_flag("--quiet", a->quiet, "No progress bar");
    r->callback([a, &run] { run = [a] { return RunRender(*a); }; });
}

}  // namespace groomlight::cli
