// groomlight render: path-trace a strand file (or a capture's strands and head).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <cmath>
#include <iostream>
#include <mutex>

#include "client/commands/commands.h"
#include "core/base/strings.h"
#include "core/bsdf/chiang_hair.h"
#include "core/capture/manifest.h"
#include "core/apply/groom_transfer.h"
#include "core/apply/strand_edits.h"
#include "core/bundle/asset_bundle.h"
#include "core/geometry/scalp_map.h"
#include "core/geometry/strand_io.h"
#include "core/render/path_tracer.h"
#include "core/scene/capture_scene.h"
#include "core/stage1/stage1_fit.h"
#include "core/stage2/residual_render.h"
#include "core/stage2/stage2_fit.h"

namespace groomlight::cli {
namespace {

struct RenderArgs {
    std::string strands, head, capture, camera_id, out_exr, out_png, env, basis, assets;
    std::vector<double> eye, target, up{0, 1, 0}, sigma_a, color, strands_offset;
    std::vector<std::vector<double>> lights, light_intensities;  ///< per --light / --light-intensity
    int turntable = 0;  ///< frames of a full turn (0: one image)
    std::string turntable_of = "camera", mp4;
    double fov = 30, scale = 1, radius = 4e-5, env_rotation = 0, env_scale = 1;
    double eumelanin = 1.3, pheomelanin = 0, beta_m = 0.3, beta_n = 0.3, alpha = 2, eta = 1.55;
    int width = 256, height = 256, spp = 16, bounces = 0, rr_depth = 5;
    uint64_t seed = 1;
    size_t subsample = 0;
    bool quiet = false, no_residual = false, json = false;
    bool width_given = false, height_given = false;  ///< on the command line (they rescale --camera)
};

Vec3d ToVec(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

// Rotation by `angle` about the vertical (+y) axis through `centre`.
Vec3d TurnPoint(const Vec3d& p, const Vec3d& centre, double angle) {
    Vec3d d = p - centre;
    double c = std::cos(angle), s = std::sin(angle);
    return centre + Vec3d(c * d.x + s * d.z, d.y, -s * d.x + c * d.z);
}

// The camera moved with the turn: world -> camera becomes R T^-1 (T the turn), so that it sees
// the turned world as it saw the original.
capture::Camera TurnCamera(const capture::Camera& cam, const Vec3d& centre, double angle) {
    capture::Camera out = cam;
    double c = std::cos(angle), s = std::sin(angle);
    const double T[3][3] = {{c, 0, s}, {0, 1, 0}, {-s, 0, c}};  // TurnPoint's rotation
    for (size_t i = 0; i < 3; ++i)
        for (size_t j = 0; j < 3; ++j) {
            double v = 0;
            for (size_t k = 0; k < 3; ++k) v += cam.R[i][k] * T[j][k];  // R T^T
            out.R[i][j] = v;
        }
    Vec3d eye = TurnPoint(cam.Position(), centre, angle);
    for (size_t i = 0; i < 3; ++i) out.t[i] = -(out.R[i][0] * eye.x + out.R[i][1] * eye.y + out.R[i][2] * eye.z);
    return out;
}

// The printf pattern of a numbered sequence: `path` itself when it has one (frames/%04d.exr),
// else _%04d before the extension.
std::string FramePattern(const std::string& path) {
    if (path.find('%') != std::string::npos) return path;
    std::filesystem::path p(path);
    return (p.parent_path() / (p.stem().string() + "_%04d" + p.extension().string())).string();
}

// Frame k of a sequence of n frames (FramePattern); `path` itself when there is none (n = 0).
std::string FramePath(const std::string& path, int k, int n) {
    if (n <= 0) return path;
    char buf[4096];
    std::snprintf(buf, sizeof(buf), FramePattern(path).c_str(), k);
    return buf;
}

// The PNG frames (printf `pattern`) as an H.264 MP4 through Debian's ffmpeg, when it is installed.
int WriteMp4(const std::string& mp4, const std::string& pattern, int frames, const std::vector<std::string>& pngs) {
    if (std::system("command -v ffmpeg > /dev/null 2>&1") != 0) {
        std::cerr << "ffmpeg is not installed (apt-get install ffmpeg): wrote the " << pngs.size() << " PNG frames, no "
                  << mp4 << "\n";
        return 0;
    }
    std::string cmd = "ffmpeg -loglevel error -y -framerate 24 -i '" + pattern +
        "' -vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2' -pix_fmt yuv420p -c:v libx264 '" + mp4 + "'";
    if (std::system(cmd.c_str()) != 0) return ReportError(absl::InternalError(StrCat("ffmpeg failed: ", cmd)));
    std::cerr << "wrote " << mp4 << " (" << frames << " frames at 24 fps)\n";
    return 0;
}

int RunRender(const RenderArgs& a);

// A strand sequence (frames/%04d.data): one image per existing frame, numbered alike.
int RenderSequence(const RenderArgs& a) {
    int rendered = 0;
    for (int k = 0;; ++k) {
        RenderArgs frame = a;
        frame.strands = FramePath(a.strands, k, 1);
        if (!std::filesystem::exists(frame.strands)) break;
        frame.out_exr = FramePath(a.out_exr, k, 1);
        if (!a.out_png.empty()) frame.out_png = FramePath(a.out_png, k, 1);
        if (int code = RunRender(frame); code != 0) return code;
        ++rendered;
    }
    if (rendered == 0)
        return ReportError(absl::NotFoundError(
            StrCat("--strands: no file '", FramePath(a.strands, 0, 1), "' (frame 0 of the sequence)")));
    return 0;
}

// Everything a render is made of, gathered step by step. Not moved once the lighting points at
// its environment.
struct RenderInputs {
    geometry::StrandSet strands;
    std::optional<geometry::HeadMesh> head;
    std::shared_ptr<const render::HeadTexture> head_texture;  ///< the capture's, when it names one
    std::optional<capture::Capture> cap;
    double radius = 0;
    std::optional<geometry::StrandSet> capture_strands;  ///< the capture's groom when other strands render
    std::optional<bundle::AssetBundle> assets;
    std::optional<render::HairMaterial> transferred;
    std::optional<stage2::ResidualModel> residual;
    bool residual_only = false;  ///< a GaussianHair-like bundle has no BSDF: its image is the residual alone
    std::vector<Vec3f> point_uvw;
    std::unique_ptr<render::HairScene> scene;
    capture::Camera camera;
    render::Lighting lighting;
    std::optional<render::Environment> env;
    render::HairMaterial material;

    const geometry::HeadMesh* head_or_null() const { return head ? &*head : nullptr; }
};

// A capture's strands and head, or files given directly; other strands on the capture's head
// (an animation frame, another groom) take the capture's appearance by its scalp map.
Status LoadGeometry(const RenderArgs& a, RenderInputs& in) {
    in.radius = a.radius;
    if (!a.capture.empty()) {
        GROOMLIGHT_ASSIGN_OR_RETURN(in.cap, capture::LoadCapture(a.capture));
        GROOMLIGHT_ASSIGN_OR_RETURN(in.strands, scene::LoadStrandsInMeters(*in.cap));
        in.radius = in.cap->hair.radius;
        if (in.cap->head) {
            GROOMLIGHT_ASSIGN_OR_RETURN(in.head, geometry::ReadHeadMesh(in.cap->Resolve(in.cap->head->mesh)));
            in.head->Scale(float(in.cap->head->scale_to_meters));
            GROOMLIGHT_ASSIGN_OR_RETURN(in.head_texture, scene::LoadHeadTexture(*in.cap, *in.head));
        }
    } else {
        if (a.strands.empty()) return absl::InvalidArgumentError("give --strands FILE or --capture DIR");
        GROOMLIGHT_ASSIGN_OR_RETURN(in.strands, geometry::ReadStrandsInMeters(a.strands, a.scale));
        if (!a.head.empty()) {
            GROOMLIGHT_ASSIGN_OR_RETURN(in.head, geometry::ReadHeadMesh(a.head));
            in.head->Scale(float(a.scale));
        }
    }
    if (in.cap && !a.strands.empty()) {
        GROOMLIGHT_ASSIGN_OR_RETURN(geometry::StrandSet other, geometry::ReadStrandsInMeters(a.strands, a.scale));
        if (!a.strands_offset.empty())
            for (Vec3f& q : other.points) q = q + Vec3f(ToVec(a.strands_offset));
        in.capture_strands = std::move(in.strands);
        in.strands = std::move(other);
    }
    return Status();
}

// Fitted assets: the volumes are looked up by the scalp map of the full groom (as in the fit).
Status LoadAssets(const RenderArgs& a, RenderInputs& in) {
    if (a.assets.empty()) return Status();
    GROOMLIGHT_ASSIGN_OR_RETURN(in.assets, bundle::ReadBundle(a.assets));
    if (!a.no_residual && in.assets->residual && in.assets->residual->model) {
        in.residual = std::move(in.assets->residual->model);
        in.residual_only = in.assets->residual->whole_image;
    }
    if (!in.capture_strands) {
        GROOMLIGHT_ASSIGN_OR_RETURN(geometry::ScalpMap map, geometry::ScalpMap::Build(in.strands, in.head_or_null()));
        in.point_uvw = map.MapPoints(in.strands);
        return Status();
    }
    GROOMLIGHT_ASSIGN_OR_RETURN(
        apply::GroomAppearance t,
        apply::TransferAppearance(in.assets->stage1, in.residual ? &*in.residual : nullptr, *in.capture_strands,
                                  in.head_or_null(), in.strands, in.radius));
    in.transferred = std::move(t.material);
    if (in.residual) in.residual = std::move(*t.residual);
    if (!a.quiet)
        std::cerr << (t.same_topology ? "the capture's groom in another pose: its appearance point for point\n"
                                      : StrCat("another groom: appearance by root position on the capture's scalp map",
                                               in.residual ? StrCat(" (residual roots matched within ",
                                                                    t.max_root_distance_uv, " in u, v)")
                                                           : "",
                                               "\n"));
    return Status();
}

Status Subsample(const RenderArgs& a, RenderInputs& in) {
    if (!a.subsample) return Status();
    if (in.transferred)
        return absl::InvalidArgumentError("--subsample cannot be combined with --capture --strands --assets");
    std::vector<uint32_t> chosen;
    geometry::StrandSet full = in.strands;
    in.strands = geometry::SubsampleStrands(full, a.subsample, a.seed, &chosen);
    if (in.point_uvw.empty()) return Status();
    std::vector<Vec3f> kept;
    for (uint32_t s : chosen)
        for (uint32_t p = full.offsets[s]; p < full.offsets[s + 1]; ++p) kept.push_back(in.point_uvw[p]);
    in.point_uvw = std::move(kept);
    return Status();
}

// The camera's view at another image size: the intrinsics scale with it (pixel centres sit at
// integers, so a pixel's edge, u + 0.5, is what scales). The aspect ratio must be kept.
StatusOr<capture::Camera> ResizedCamera(const capture::Camera& cam, int width, int height) {
    const double sx = double(width) / cam.width, sy = double(height) / cam.height;
    if (std::abs(sx - sy) > 0.5 / std::min(cam.width, cam.height))
        return absl::InvalidArgumentError(StrCat("--width ", width, " --height ", height, ": camera '", cam.id, "' is ",
                                                 cam.width, "x", cam.height,
                                                 "; give a size of the same aspect ratio (or one of the two "
                                                 "flags with the other scaled to match)"));
    capture::Camera out = cam;
    out.width = width;
    out.height = height;
    out.fx *= sx;
    out.fy *= sy;
    out.skew *= sx;
    out.cx = (cam.cx + 0.5) * sx - 0.5;
    out.cy = (cam.cy + 0.5) * sy - 0.5;
    return out;
}

// From the capture by id, or look-at flags (default: framing the hair's bounds).
StatusOr<capture::Camera> ChooseCamera(const RenderArgs& a, const RenderInputs& in) {
    if (in.cap && !a.camera_id.empty()) {
        auto it = std::find_if(in.cap->cameras.begin(), in.cap->cameras.end(),
                               [&](const auto& c) { return c.id == a.camera_id; });
        if (it == in.cap->cameras.end())
            return absl::NotFoundError(StrCat("--camera: no camera '", a.camera_id, "' in the capture"));
        if (!a.width_given && !a.height_given) return *it;
        // One of the two alone keeps the camera's aspect ratio.
        const int w = a.width_given ? a.width : int(std::lround(double(a.height) * it->width / it->height));
        const int h = a.height_given ? a.height : int(std::lround(double(a.width) * it->height / it->width));
        return ResizedCamera(*it, w, h);
    }
    Vec3d lo(in.scene->bounds_min()), hi(in.scene->bounds_max());
    Vec3d centre = (lo + hi) * 0.5;
    double extent = Length(hi - lo);
    Vec3d target = a.target.empty() ? centre : ToVec(a.target);
    Vec3d eye =
        a.eye.empty() ? centre + Vec3d(0, 0, 1.2 * extent / std::tan(a.fov * M_PI / 360.0)) * 0.5 : ToVec(a.eye);
    return capture::Camera::LookAt("cli", a.width, a.height, eye, target, ToVec(a.up), a.fov);
}

// The environment, the point lights (coloured, one intensity for all or one each), or a default
// key light near the camera.
Status SetUpLighting(const RenderArgs& a, RenderInputs& in) {
    if (!a.env.empty()) {
        GROOMLIGHT_ASSIGN_OR_RETURN(in.env,
                                    render::Environment::Load(a.env, float(a.env_rotation), float(a.env_scale)));
        in.lighting.environment = &*in.env;
    }
    if (a.light_intensities.size() > 1 && a.light_intensities.size() != a.lights.size())
        return absl::InvalidArgumentError(
            StrCat("--light-intensity: give one (for every light) or one per --light; got ", a.light_intensities.size(),
                   " for ", a.lights.size(), " lights"));
    auto intensity = [&](size_t i) {
        return a.light_intensities.empty() ? Vec3d(1, 1, 1)
                                           : ToVec(a.light_intensities[a.light_intensities.size() == 1 ? 0 : i]);
    };
    for (size_t i = 0; i < a.lights.size(); ++i)
        in.lighting.point_lights.push_back({StrCat("light", i), ToVec(a.lights[i]), intensity(i)});
    if (a.lights.empty() && !in.env)
        in.lighting.point_lights.push_back({"default", in.camera.Position() + Vec3d(0, 0.3, 0), intensity(0)});
    return Status();
}

// The material flags, or the bundle's material with its strand-selection edits.
Status BuildMaterial(const RenderArgs& a, RenderInputs& in) {
    render::HairMaterial& m = in.material;
    bsdf::Rgb<double> sa = bsdf::SigmaAFromConcentration(a.eumelanin, a.pheomelanin);
    if (!a.color.empty())
        sa = bsdf::SigmaAFromReflectance(bsdf::Rgb<double>(a.color[0], a.color[1], a.color[2]), a.beta_n);
    if (!a.sigma_a.empty()) sa = {a.sigma_a[0], a.sigma_a[1], a.sigma_a[2]};
    m.sigma_a = Vec3f(sa);
    m.beta_m = float(a.beta_m);
    m.beta_n = float(a.beta_n);
    m.alpha_degrees = float(a.alpha);
    m.eta = float(a.eta);
    if (!in.assets) return Status();
    m = in.transferred ? *in.transferred : in.assets->stage1.ToMaterial(in.point_uvw);
    // Strand-selection edits (groomlight edit --strand-ids/--box) belong to the capture's groom.
    const auto& edits = in.assets->strand_absorption;
    if (edits && (!in.capture_strands || apply::SameTopology(*in.capture_strands, in.strands)))
        return apply::ApplyStrandAbsorption(*edits, in.strands, m);
    if (edits)
        std::cerr << "warning: the bundle's per-strand edits belong to the capture's groom; another groom gets the "
                     "volume's colour\n";
    return Status();
}

// A progress bar on stderr: a line update per percent on a terminal, tenths in a log file.
render::RenderControl ProgressBar(bool quiet) {
    render::RenderControl control;
    if (quiet) return control;
    auto print = std::make_shared<std::mutex>();
    auto last_percent = std::make_shared<int>(-1);
    const auto start = std::chrono::steady_clock::now();
    const bool tty = isatty(STDERR_FILENO) != 0;
    control.progress = [=](int done, int total) {
        std::lock_guard<std::mutex> lock(*print);
        int percent = 100 * done / total;
        if (percent == *last_percent) return;
        if (!tty && percent % 10 != 0 && done != total) return;
        *last_percent = percent;
        double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        double eta_s = done > 0 ? el * (total - done) / done : 0;
        int bar = 30 * done / total;
        std::cerr << (tty ? "\r" : "") << "render [" << std::string(size_t(bar), '#')
                  << std::string(size_t(30 - bar), ' ') << "] " << done << "/" << total << " rows, " << int(el)
                  << " s, ETA " << int(eta_s) << " s   " << (tty ? "" : "\n") << std::flush;
    };
    return control;
}

// Frame k of a turntable (or the one image): the camera, the lights or the environment turned
// about the vertical axis through the hair's centre, 360 / N degrees a frame; the residual on
// top; EXR (and PNG) written. Returns the PNG written, if any.
StatusOr<std::string> RenderFrame(const RenderArgs& a, const RenderInputs& in, const render::RenderSettings& settings,
                                  const render::RenderControl& control, int k, const std::string& png_path) {
    const int frames = std::max(1, a.turntable);
    const double angle = a.turntable ? 2 * M_PI * k / frames : 0.0;
    const Vec3d centre = (Vec3d(in.scene->bounds_min()) + Vec3d(in.scene->bounds_max())) * 0.5;
    capture::Camera frame_camera = in.camera;
    render::Lighting frame_lighting = in.lighting;
    std::optional<render::Environment> frame_env;
    if (a.turntable_of == "camera") frame_camera = TurnCamera(in.camera, centre, angle);
    if (a.turntable_of == "light")
        for (auto& l : frame_lighting.point_lights) l.position = TurnPoint(l.position, centre, angle);
    if (a.turntable_of == "env" && in.env) {
        frame_env = in.env->WithRotation(float(a.env_rotation + angle * 180 / M_PI));
        frame_lighting.environment = &*frame_env;
    }
    std::string exr = FramePath(a.out_exr, k, a.turntable),
                png = png_path.empty() ? "" : FramePath(png_path, k, a.turntable);
    if (a.turntable && !a.quiet) std::cerr << "frame " << k + 1 << "/" << frames << "\n";
    render::RenderStats stats;
    capture::Image image(frame_camera.width, frame_camera.height, 4);
    if (!in.residual_only) {
        GROOMLIGHT_ASSIGN_OR_RETURN(
            image,
            render::RenderImage(*in.scene, in.material, frame_camera, frame_lighting, settings, &stats, control));
        if (!a.quiet) std::cerr << "\n";
    }
    if (in.residual) {
        // Stage 2: the residual raster (shadowed like the fit) on top of the path-traced image.
        stage2::ResidualLighting rl;
        rl.point_lights = frame_lighting.point_lights;
        rl.environment = frame_lighting.environment;
        GROOMLIGHT_ASSIGN_OR_RETURN(
            capture::Image res,
            stage2::RenderResidual(*in.residual, in.strands, in.radius, frame_camera, rl, in.scene.get()));
        stage2::AddResidual(image, res);
    }
    GROOMLIGHT_RETURN_IF_ERROR(capture::WriteExr(exr, image, /*half=*/false));
    if (!png.empty()) {
        // The PNG is for looking at: RGB only (alpha, hair coverage, stays in the EXR).
        capture::Image rgb(image.width, image.height, 3);
        for (size_t i = 0, n = size_t(image.width) * image.height; i < n; ++i)
            for (size_t c = 0; c < 3; ++c) rgb.pixels[3 * i + c] = image.pixels[4 * i + c];
        GROOMLIGHT_RETURN_IF_ERROR(capture::WritePng(png, rgb));
    }
    if (a.json) {
        PrintJsonLine({{"exr", exr},
                       {"png", png},
                       {"width", frame_camera.width},
                       {"height", frame_camera.height},
                       {"spp", a.spp},
                       {"bounces", settings.max_bounces},
                       {"strands", in.strands.num_strands()},
                       {"point_lights", frame_lighting.point_lights.size()},
                       {"environment", frame_lighting.environment != nullptr},
                       {"residual", in.residual.has_value()},
                       {"seconds", stats.seconds},
                       {"nonfinite_samples", stats.nonfinite_samples}});
        return png;
    }
    std::cout << "rendered " << frame_camera.width << "x" << frame_camera.height << " at " << a.spp << " spp, "
              << settings.max_bounces << " bounces, " << in.strands.num_strands() << " strands, "
              << frame_lighting.point_lights.size() << " point light(s)"
              << (frame_lighting.environment ? " and an environment" : "") << " in " << stats.seconds << " s ("
              << stats.total_rays() / std::max(1e-9, stats.seconds) / 1e6 << " Mrays/s); wrote " << exr
              << (png.empty() ? "" : " and " + png)
              << (in.residual     ? " (stage 1 + residual)"
                      : in.assets ? " (stage 1 only)"
                                  : "")
              << "\n";
    if (stats.nonfinite_samples) std::cout << "warning: " << stats.nonfinite_samples << " non-finite samples zeroed\n";
    return png;
}

Status PrepareRender(const RenderArgs& a, RenderInputs& in) {
    GROOMLIGHT_RETURN_IF_ERROR(LoadGeometry(a, in));
    GROOMLIGHT_RETURN_IF_ERROR(LoadAssets(a, in));
    GROOMLIGHT_RETURN_IF_ERROR(Subsample(a, in));
    render::SceneOptions scene_options;
    scene_options.default_radius = float(in.radius);
    // The capture states its curves; a bare strand file gets the default (through the points).
    std::string basis = a.basis;
    if (basis.empty()) basis = in.cap ? in.cap->hair.curve_basis : render::CurveBasisName(scene_options.basis);
    GROOMLIGHT_ASSIGN_OR_RETURN(scene_options.basis, render::CurveBasisFromName(basis));
    GROOMLIGHT_ASSIGN_OR_RETURN(in.scene, render::HairScene::Create(in.strands, in.head_or_null(), scene_options));
    GROOMLIGHT_ASSIGN_OR_RETURN(in.camera, ChooseCamera(a, in));
    GROOMLIGHT_RETURN_IF_ERROR(SetUpLighting(a, in));
    return BuildMaterial(a, in);
}

int RunRender(const RenderArgs& a) {
    if (!a.mp4.empty() && a.turntable <= 0) return ReportError(absl::InvalidArgumentError("--mp4 needs --turntable N"));
    if (std::filesystem::path(a.out_exr).extension() != ".exr")
        return ReportError(absl::InvalidArgumentError(
            StrCat("-o '", a.out_exr,
                   "': the render is linear HDR radiance, written as OpenEXR (.exr); for a picture "
                   "to look at, add --png FILE.png (sRGB)")));
    if (a.strands.find('%') != std::string::npos) return RenderSequence(a);
    RenderInputs in;
    if (Status s = PrepareRender(a, in); !s.ok()) return ReportError(s);
    render::RenderSettings settings;
    settings.spp = a.spp;
    // --bounces, else the depth the bundle was fitted with, else 8.
    settings.max_bounces = a.bounces > 0 ? a.bounces : in.assets ? bundle::BundleBounces(*in.assets, 8) : 8;
    settings.rr_depth = a.rr_depth;
    settings.seed = a.seed;
    if (in.cap) {  // the manifest's albedo, else the bundle's fitted one
        settings.head_albedo =
            in.assets ? stage1::HeadAlbedoFor(*in.cap, in.assets->stage1) : scene::HeadAlbedo(*in.cap);
        settings.head_texture = in.head_texture.get();
    }
    const render::RenderControl control = ProgressBar(a.quiet);
    // PNG frames: --png's, or beside the EXRs when only the MP4 asks for them.
    const std::string png_path = !a.out_png.empty() || a.mp4.empty()
        ? a.out_png
        : std::filesystem::path(a.out_exr).replace_extension(".png").string();
    const int frames = std::max(1, a.turntable);
    std::vector<std::string> pngs;
    for (int k = 0; k < frames; ++k) {
        auto png = RenderFrame(a, in, settings, control, k, png_path);
        if (!png.ok()) return ReportError(png.status());
        if (!png->empty()) pngs.push_back(*png);
    }
    if (!a.mp4.empty()) return WriteMp4(a.mp4, FramePattern(png_path), frames, pngs);
    return 0;
}

}  // namespace

void AddRenderCommands(CLI::App& app, Runner& run) {
    auto a = std::make_shared<RenderArgs>();
    CLI::App* r = app.add_subcommand("render",
                                     "Path-trace hair with the Chiang BSDF under a point light or an "
                                     "environment map; writes a linear EXR with alpha (and optionally an sRGB PNG)");
    auto* geo = r->add_option_group("geometry", "what to render");
    geo->add_option("--strands", a->strands, "Strand file (.hair, .data, .tfx, .ply)");
    geo->add_option("--head", a->head, "Head mesh (.obj, .ply), a diffuse occluder");
    geo->add_option("--scale", a->scale, "Metres per file unit for --strands/--head")->capture_default_str();
    geo->add_option(
        "--capture", a->capture,
        "Capture directory: its strands, head and cameras. With --strands and --assets, the "
        "strands render on the capture's head with its fitted appearance: an animation frame of the groom (same strand "
        "count and points) point for point, any other groom by root position on the capture's scalp map; "
        "--strands 'frames/%04d.data' renders every frame of a sequence");
    geo->add_option("--strands-offset", a->strands_offset,
                    "Metres added to --strands after --scale (to place another groom on the head)")
        ->expected(3);
    geo->add_option("--subsample", a->subsample, "Render only this many strands (chosen from --seed)");
    geo->add_option("--radius", a->radius, "Fibre radius in metres when the file has none")->capture_default_str();
    geo->add_option("--basis", a->basis,
                    "Curve through each strand's points: linear, bspline (near them) or catmull_rom (through "
                    "them, as pbrt scenes converted from polylines); default: the capture's "
                    "hair.curve_basis, else catmull_rom")
        ->check(CLI::IsMember({"linear", "bspline", "catmull_rom"}))
        ->check(CLI::IsMember({"linear", "bspline", "catmull_rom"}));
    auto* cam = r->add_option_group("camera", "capture camera or look-at");
    cam->add_option("--camera", a->camera_id, "Camera id in --capture");
    cam->add_option("--eye", a->eye, "Camera position x y z (default: in front of the hair, +z)")->expected(3);
    cam->add_option("--target", a->target, "Look-at point x y z (default: centre of the hair)")->expected(3);
    cam->add_option("--up", a->up, "Up vector")->expected(3)->capture_default_str();
    cam->add_option("--fov", a->fov, "Vertical field of view, degrees")->capture_default_str();
    auto* width = cam->add_option("--width", a->width, "Image width (with --camera: the camera rescaled to it)")
                      ->check(CLI::Range(1, 16384))
                      ->capture_default_str();
    auto* height = cam->add_option("--height", a->height, "Image height (with --camera: the camera rescaled to it)")
                       ->check(CLI::Range(1, 16384))
                       ->capture_default_str();
    auto* light = r->add_option_group("lighting", "point light and/or environment");
    light
        ->add_option("--light", a->lights,
                     "Point light position x y z; repeat for more lights (default: one above the camera)")
        ->expected(3)
        ->allow_extra_args(false);
    light
        ->add_option(
            "--light-intensity", a->light_intensities,
            "Radiant intensity RGB (W/sr) of every light, or repeated: one per --light, in order (default 1 1 1)")
        ->expected(3)
        ->allow_extra_args(false);
    light->add_option("--env", a->env, "Lat-long environment map (.exr, .hdr)");
    light->add_option("--env-rotation", a->env_rotation, "Rotate the environment about +y, degrees");
    light->add_option("--env-scale", a->env_scale, "Multiply the environment")->capture_default_str();
    auto* mat = r->add_option_group("material", "Chiang hair parameters");
    mat->add_option("--sigma-a", a->sigma_a, "Absorption RGB per unit radius (overrides melanin and colour)")
        ->expected(3);
    mat->add_option("--color", a->color, "Target reflectance RGB in (0,1] (overrides melanin)")->expected(3);
    mat->add_option("--eumelanin", a->eumelanin, "Eumelanin concentration")->capture_default_str();
    mat->add_option("--pheomelanin", a->pheomelanin, "Pheomelanin concentration")->capture_default_str();
    mat->add_option("--beta-m", a->beta_m, "Longitudinal roughness [0.01, 1]")->capture_default_str();
    mat->add_option("--beta-n", a->beta_n, "Azimuthal roughness [0.01, 1]")->capture_default_str();
    mat->add_option("--alpha", a->alpha, "Cuticle tilt, degrees")->capture_default_str();
    mat->add_option("--eta", a->eta, "Index of refraction (>= 1)")->capture_default_str();
    mat->add_option(
        "--assets", a->assets,
        "Fitted appearance bundle (groomlight fit -o DIR): global parameters, absorption volume and "
        "rotation correctives replace the material flags; the stage-2 residual is added when the bundle has one");
    mat->add_flag("--no-residual", a->no_residual, "With --assets: render stage 1 only (no stage-2 residual)");
    auto* q = r->add_option_group("quality", "sampling");
    q->add_option("--spp", a->spp, "Samples per pixel")->check(CLI::Range(1, 1 << 20))->capture_default_str();
    q->add_option("--bounces", a->bounces,
                  "Maximum scattering events (1 = direct only; default: the --assets bundle's fitted depth, else 8)")
        ->check(CLI::Range(1, 1024))
        ->capture_default_str();
    q->add_option("--rr-depth", a->rr_depth, "Russian roulette from this bounce on")->capture_default_str();
    q->add_option("--seed", a->seed, "Random seed (same seed, same image)")->capture_default_str();
    r->add_option("-o,--out", a->out_exr, "Output EXR (linear RGBA, float)")->required();
    r->add_option("--png", a->out_png, "Also write an sRGB PNG");
    auto* turn = r->add_option_group("turntable", "an image sequence of a full turn");
    turn->add_option(
            "--turntable", a->turntable,
            "Frames of a full turn about the vertical axis through the hair (0: one image); "
            "-o and --png get a frame number: a printf pattern (frames/%04d.exr) or _NNNN before the extension")
        ->check(CLI::Range(0, 100000));
    turn->add_option("--turntable-of", a->turntable_of, "What turns: camera, light (every point light) or env")
        ->check(CLI::IsMember({"camera", "light", "env"}))
        ->capture_default_str();
    turn->add_option("--mp4", a->mp4, "Also encode the frames as an MP4 (needs ffmpeg: apt-get install ffmpeg)");
    r->add_flag("--quiet", a->quiet, "No progress bar");
    r->add_flag("--json", a->json, "Print one JSON object per image written (and nothing else on stdout)");
    r->callback([a, &run, width, height] {
        a->height_given = height->count() > 0;
        a->width_given = width->count() > 0;
        run = [a] { return RunRender(*a); };
    });
}

}  // namespace groomlight::cli
