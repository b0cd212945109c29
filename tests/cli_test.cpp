// Runs the real groomlight binary as a user would and checks its output and exit codes.
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/capture/image_io.h"
#include "core/geometry/strand_io.h"

namespace {

const std::string kBin = std::string(GROOMLIGHT_BIN_DIR) + "/groomlight";
const std::string kData = GROOMLIGHT_SHARED_DATA;

struct Result {
    int code;
    std::string out;
};

// Runs a shell command line; what it prints on stdout, and its exit code.
Result RunShell(const std::string& cmd) {
    FILE* pipe = popen(cmd.c_str(), "r");
    std::string out;
    std::array<char, 4096> buf;
    size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.append(buf.data(), n);
    int status = pclose(pipe);
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

// The tool with `args`, stdout and stderr together.
Result RunCli(const std::string& args) { return RunShell(kBin + " " + args + " 2>&1"); }

// Stdout alone (progress on stderr is dropped): what a script reads.
Result RunCliStdout(const std::string& args) { return RunShell(kBin + " " + args + " 2>/dev/null"); }

// Every stdout line of `out` is a JSON object; returns them.
std::vector<nlohmann::json> JsonLines(const std::string& out) {
    std::vector<nlohmann::json> lines;
    std::istringstream in(out);
    for (std::string line; std::getline(in, line);) {
        auto j = nlohmann::json::parse(line, nullptr, false);
        EXPECT_FALSE(j.is_discarded()) << "not JSON: " << line;
        if (!j.is_discarded()) lines.push_back(j);
    }
    return lines;
}

// With --json, synth, render and fit --local print only JSON on stdout.
TEST(Cli, JsonOutputIsOnlyJson) {
    const auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli" / "json";
    std::filesystem::create_directories(dir);
    Result synth = RunCliStdout("synth --preset tiny --overwrite --json --out " + (dir / "tiny").string());
    ASSERT_EQ(synth.code, 0) << synth.out;
    auto s = JsonLines(synth.out);
    ASSERT_EQ(s.size(), 1u) << synth.out;
    EXPECT_EQ(s[0]["frames"], 32);
    EXPECT_EQ(s[0]["capture"], (dir / "tiny").string());
    Result render = RunCliStdout("render --capture " + (dir / "tiny").string() +
                                 " --camera cam00 --spp 2 --bounces 1 --json -o " + (dir / "r.exr").string());
    ASSERT_EQ(render.code, 0) << render.out;
    auto r = JsonLines(render.out);
    ASSERT_EQ(r.size(), 1u) << render.out;
    EXPECT_EQ(r[0]["width"], 64);
    EXPECT_EQ(r[0]["exr"], (dir / "r.exr").string());
    Result estimate = RunCliStdout("fit --local " + kData + "/pbrt_lite --estimate --json");
    ASSERT_EQ(estimate.code, 0) << estimate.out;
    auto e = JsonLines(estimate.out);
    ASSERT_EQ(e.size(), 2u) << estimate.out;
    EXPECT_EQ(e[1]["stage"], 2);
    EXPECT_GT(e[0]["estimate"]["peak_bytes"].get<double>(), e[0]["estimate"]["memory"]["path caches"].get<double>());
    // The smaller commands: one JSON line each, with the figures their text gives.
    const std::string tiny = (dir / "tiny").string();
    auto one_line = [](const std::string& args) {
        Result result = RunCliStdout(args);
        EXPECT_EQ(result.code, 0) << args << ": " << result.out;
        auto lines = JsonLines(result.out);
        EXPECT_EQ(lines.size(), 1u) << args << ": " << result.out;
        return lines.empty() ? nlohmann::json() : lines[0];
    };
    EXPECT_EQ(one_line("strands convert " + tiny + "/hair.hair " + (dir / "h.data").string() + " --json")["wrote"],
              (dir / "h.data").string());
    EXPECT_EQ(one_line("bsdf eval --csv " + kData + "/../reference/pbrt_v3_hair_golden.csv --json")["rows"].size(),
              one_line("bsdf eval --csv " + kData + "/../reference/pbrt_v3_hair_golden.csv --json --out " +
                       (dir / "f.csv").string())["rows"]
                  .get<size_t>());
    EXPECT_EQ(one_line("bsdf plot --out " + (dir / "lobes.png").string() + " --width 64 --json")["height"], 32);
    EXPECT_EQ(one_line("capture export " + tiny + " --format nerfstudio -o " + (dir / "transforms.json").string() +
                       " --lights " + (dir / "lights.json").string() + " --json")["cameras"],
              4);
    std::filesystem::remove_all(dir / "imported");
    Result imported = RunCliStdout("capture import --cameras " + (dir / "transforms.json").string() + " --lights " +
                                   (dir / "lights.json").string() + " --frames '" + tiny +
                                   "/images/{camera}_{light}.exr' --strands " + tiny + "/hair.hair --json -o " +
                                   (dir / "imported").string());
    auto doc = nlohmann::json::parse(imported.out, nullptr, false);
    ASSERT_FALSE(doc.is_discarded()) << imported.out;
    EXPECT_EQ(doc["imported"]["cameras"], 4);
    EXPECT_TRUE(doc.contains("valid")) << imported.out;
}

TEST(Cli, VersionOnBothBinaries) {
    for (const std::string bin : {"groomlight", "groomlightd"}) {
        Result r = RunShell(std::string(GROOMLIGHT_BIN_DIR) + "/" + bin + " --version 2>&1");
        EXPECT_EQ(r.code, 0) << bin;
        EXPECT_EQ(r.out.rfind(bin + " 0.", 0), 0u) << r.out;
        EXPECT_NE(r.out.find("(git "), std::string::npos) << r.out;
    }
}

TEST(Cli, StrandsInfoJson) {
    Result r = RunCli("strands info --json " + kData + "/sintel/sintel_hair_16pt.tfx");
    ASSERT_EQ(r.code, 0) << r.out;
    auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["strands"], 11400);
    EXPECT_EQ(j["points"], 182400);
    EXPECT_EQ(j["min_points"], 16);
    EXPECT_EQ(j["max_points"], 16);
    EXPECT_NEAR(j["bbox_min"][1].get<double>(), 1.396, 0.002);
    EXPECT_NEAR(j["mean_length"].get<double>(), 0.103, 0.002);
}

// A file name that is not UTF-8 is reported in --json output, not an "internal error".
TEST(Cli, JsonOutputSurvivesANonUtf8FileName) {
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli";
    std::filesystem::create_directories(dir);
    const std::string name = (dir / "tail\xff\xfe.tfx").string();
    std::filesystem::copy_file(kData + "/ponytail/tail.tfx", name, std::filesystem::copy_options::overwrite_existing);
    Result r = RunCli("strands info --json '" + name + "'");
    ASSERT_EQ(r.code, 0) << r.out;
    auto j = nlohmann::json::parse(r.out, nullptr, false);
    ASSERT_TRUE(j.is_object()) << r.out;
    EXPECT_EQ(j["strands"], 255);
}

TEST(Cli, ConvertRoundTrip) {
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli";
    std::filesystem::create_directories(dir);
    Result r = RunCli("strands convert " + kData + "/ponytail/tail.tfx " + (dir / "tail.data").string());
    ASSERT_EQ(r.code, 0) << r.out;
    r = RunCli("strands convert " + (dir / "tail.data").string() + " " + (dir / "tail.ply").string());
    ASSERT_EQ(r.code, 0) << r.out;
    auto a = groomlight::geometry::ReadStrands(kData + "/ponytail/tail.tfx");
    auto b = groomlight::geometry::ReadStrands(dir / "tail.ply");
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->points, b->points);
    EXPECT_EQ(a->offsets, b->offsets);
}

TEST(Cli, BadArgumentsGiveUsageAndNonZeroExit) {
    Result none = RunCli("");
    EXPECT_EQ(none.code, 2);
    Result unknown = RunCli("strands info");
    EXPECT_EQ(unknown.code, 2);
    EXPECT_NE(unknown.out.find("FILE"), std::string::npos) << unknown.out;
    Result flag = RunCli("strands info --frobnicate x.hair");
    EXPECT_EQ(flag.code, 2);
    Result help = RunCli("strands convert --help");
    EXPECT_EQ(help.code, 0);
    EXPECT_NE(help.out.find("--resample"), std::string::npos);
}

TEST(Cli, MissingAndCorruptFilesNamed) {
    Result missing = RunCli("strands info /no/such/file.hair");
    EXPECT_EQ(missing.code, 3);
    EXPECT_NE(missing.out.find("/no/such/file.hair"), std::string::npos);
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli";
    std::filesystem::create_directories(dir);
    FILE* f = fopen((dir / "bad.hair").c_str(), "wb");
    fputs("HAIRxx", f);
    fclose(f);
    Result bad = RunCli("strands info " + (dir / "bad.hair").string());
    EXPECT_EQ(bad.code, 2);
    EXPECT_NE(bad.out.find("byte offset"), std::string::npos) << bad.out;
    Result nocap = RunCli("capture check " + dir.string());
    EXPECT_NE(nocap.code, 0);
    EXPECT_NE(nocap.out.find("capture.json"), std::string::npos) << nocap.out;
}

}  // namespace

namespace {

TEST(Cli, BsdfEvalReproducesGoldenCsv) {
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli";
    std::filesystem::create_directories(dir);
    std::string golden = kData + "/../reference/pbrt_v3_hair_golden.csv";
    Result r = RunCli("bsdf eval --csv " + golden + " --out " + (dir / "f.csv").string());
    ASSERT_EQ(r.code, 0) << r.out;
    std::ifstream ref(golden), got(dir / "f.csv");
    std::string ref_line, got_line;
    std::getline(ref, ref_line);
    std::getline(got, got_line);
    EXPECT_EQ(got_line, "f_r,f_g,f_b,pdf");
    int rows = 0;
    while (std::getline(ref, ref_line) && std::getline(got, got_line)) {
        std::vector<double> refv, gotv;
        std::stringstream rs(ref_line), gs(got_line);
        for (std::string c; std::getline(rs, c, ',');) refv.push_back(std::stod(c));
        for (std::string c; std::getline(gs, c, ',');) gotv.push_back(std::stod(c));
        ASSERT_EQ(gotv.size(), 4u);
        for (int k = 0; k < 4; ++k) {
            double want = refv[size_t(14 + k)];
            EXPECT_LE(std::abs(gotv[size_t(k)] - want), std::max(1e-6, 1e-3 * std::abs(want))) << "row " << rows;
        }
        ++rows;
    }
    EXPECT_GE(rows, 100);
}

TEST(Cli, RenderWritesExrWithAlphaAndPng) {
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli";
    std::filesystem::create_directories(dir);
    Result r = RunCli("render --quiet --strands " + kData + "/sintel/sintel_hair_16pt.tfx --head " + kData +
                      "/sintel/head.obj --width 48 --height 40 --spp 2 --bounces 2 --eye 0.25 1.62 0.45 "
                      "--target 0 1.55 0 -o " +
                      (dir / "r.exr").string() + " --png " + (dir / "r.png").string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(std::filesystem::exists(dir / "r.png"));
    Result bad = RunCli("render --strands " + kData + "/sintel/sintel_hair_16pt.tfx --bounces 0 -o x.exr");
    EXPECT_EQ(bad.code, 2);
    Result help = RunCli("render --help");
    EXPECT_NE(help.out.find("--env-rotation"), std::string::npos);
}

// Alpha-weighted centroid of an RGBA image, in pixel coordinates (centres at integers).
std::array<double, 2> AlphaCentroid(const groomlight::capture::Image& im) {
    double sx = 0, sy = 0, sw = 0;
    for (int y = 0; y < im.height; ++y)
        for (int x = 0; x < im.width; ++x) {
            const double w = im.at(x, y, 3);
            sx += w * x, sy += w * y, sw += w;
        }
    return {sx / sw, sy / sw};
}

// --width/--height with --camera rescale the camera: the hair lands where the full-size view
// puts it, scaled; a size of another aspect ratio is refused; -o must be an EXR.
TEST(Cli, RenderRescalesACaptureCameraAndWritesPicturesOnlyThroughPng) {
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli" / "resize";
    std::filesystem::create_directories(dir);
    const std::string base = "render --quiet --capture " + kData + "/pbrt_lite --camera cam00 --spp 256 --bounces 1 ";
    Result full = RunCli(base + "-o " + (dir / "full.exr").string());
    Result half = RunCli(base + "--width 40 -o " + (dir / "half.exr").string());
    ASSERT_EQ(full.code, 0) << full.out;
    ASSERT_EQ(half.code, 0) << half.out;
    auto a = groomlight::capture::ReadImage(dir / "full.exr"), b = groomlight::capture::ReadImage(dir / "half.exr");
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->width, 80);
    EXPECT_EQ(b->width, 40);
    EXPECT_EQ(b->height, 40) << "one size flag keeps the aspect ratio";
    auto ca = AlphaCentroid(*a), cb = AlphaCentroid(*b);
    for (int k = 0; k < 2; ++k)
        EXPECT_NEAR((ca[size_t(k)] + 0.5) * 0.5 - 0.5, cb[size_t(k)], 0.15) << k;  // cx * 0.5 would be 0.25 off
    Result skewed = RunCli(base + "--width 40 --height 30 -o " + (dir / "bad.exr").string());
    EXPECT_EQ(skewed.code, 2);
    EXPECT_NE(skewed.out.find("same aspect ratio"), std::string::npos) << skewed.out;
    Result png = RunCli(base + "-o " + (dir / "x.png").string());
    EXPECT_EQ(png.code, 2);
    EXPECT_NE(png.out.find("--png FILE.png (sRGB)"), std::string::npos) << png.out;
    EXPECT_FALSE(std::filesystem::exists(dir / "x.png"));
}

// pbrt_lite's cameras and lights out to each lab format and back in through `capture import`:
// the same cameras to 1e-9, the same frames, and a render through the import equals the original's.
TEST(Cli, CaptureImportFromEachFormatRendersAsTheOriginal) {
    const auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli" / "import";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    const std::string src = kData + "/pbrt_lite";
    const auto original = nlohmann::json::parse(std::ifstream(src + "/capture.json"));
    const std::string render = " --quiet --camera cam02 --spp 4 --bounces 2 --seed 5 -o ";
    ASSERT_EQ(RunCli("render --capture " + src + render + (dir / "original.exr").string()).code, 0);
    auto reference = groomlight::capture::ReadImage(dir / "original.exr");
    ASSERT_TRUE(reference.ok());
    for (const std::string format : {"nerfstudio", "colmap-text", "colmap-bin"}) {
        const std::string cams = (dir / (format == "nerfstudio" ? "transforms.json" : format)).string();
        Result ex = RunCli("capture export " + src + " --format " + format + " -o " + cams + " --lights " +
                           (dir / "lights.json").string());
        ASSERT_EQ(ex.code, 0) << ex.out;
        const auto cap = dir / ("cap_" + format);
        Result im = RunCli("capture import --cameras " + cams + " --lights " + (dir / "lights.json").string() +
                           " --frames '" + src + "/images/{camera}_{light}.exr' --masks '" + src +
                           "/masks/{camera}.png' --strands " + src + "/hair.tfx --head " + src +
                           "/head.obj --scale 0.01 --radius 6e-05 --head-albedo 0.45 0.32 0.26 "
                           "--test-cameras cam01,cam04 --test-lights L000,L009,L011,L015 -o " +
                           cap.string());
        ASSERT_EQ(im.code, 0) << im.out;
        EXPECT_NE(im.out.find("is valid"), std::string::npos) << im.out;
        const auto imported = nlohmann::json::parse(std::ifstream(cap / "capture.json"));
        ASSERT_EQ(imported["frames"].size(), original["frames"].size()) << format;
        // Back-lit as pbrt_lite's README labels its frames: cam01_L015 back-lit (TT), cam01_L011
        // front-lit, cam04_L000 lit from the top.
        for (const auto& f : imported["frames"]) {
            const std::string name = f["camera"].get<std::string>() + "_" + f["light"].get<std::string>();
            const bool back_lit = f.contains("extra") && f["extra"].value("back_lit", false);
            if (name == "cam01_L015") {
                EXPECT_TRUE(back_lit) << name;
            } else if (name == "cam01_L011" || name == "cam04_L000") {
                EXPECT_FALSE(back_lit) << name;
            }
        }
        ASSERT_EQ(imported["cameras"].size(), original["cameras"].size());
        for (size_t c = 0; c < original["cameras"].size(); ++c)
            for (const char* key : {"K", "world_to_camera"})
                for (size_t r = 0; r < 3; ++r)
                    for (size_t k = 0; k < original["cameras"][c][key][r].size(); ++k)
                        EXPECT_NEAR(imported["cameras"][c][key][r][k].get<double>(),
                                    original["cameras"][c][key][r][k].get<double>(), 1e-9)
                            << format << " camera " << c << " " << key;
        ASSERT_EQ(RunCli("render --capture " + cap.string() + render + (dir / (format + ".exr")).string()).code, 0);
        auto image = groomlight::capture::ReadImage(dir / (format + ".exr"));
        ASSERT_TRUE(image.ok());
        ASSERT_EQ(image->pixels.size(), reference->pixels.size());
        double worst = 0;
        for (size_t i = 0; i < image->pixels.size(); ++i)
            worst = std::max(worst, double(std::abs(image->pixels[i] - reference->pixels[i])));
        EXPECT_LE(worst, 1e-5) << format;
    }
    Result no_pattern = RunCli("capture import --cameras " + (dir / "transforms.json").string() + " --lights " +
                               (dir / "lights.json").string() + " --frames x.exr --strands " + src + "/hair.tfx -o " +
                               (dir / "bad").string());
    EXPECT_EQ(no_pattern.code, 2);
    EXPECT_NE(no_pattern.out.find("needs both {camera} and {light}"), std::string::npos) << no_pattern.out;
}

// Light adds linearly: with the same seed the camera paths are the same, so an image under two
// lights is the sum of the images under each. A turntable's first frame is the plain image.
TEST(Cli, RenderSumsItsLightsAndTurnsATurntable) {
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli" / "lights";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    const std::string base = "render --quiet --strands " + kData +
        "/sintel/sintel_hair_16pt.tfx --width 40 --height 32 --spp 2 "
        "--bounces 3 --eye 0.25 1.62 0.45 --target 0 1.55 0 ";
    const std::string a = "--light 0.5 2 1", b = "--light -0.5 1.8 0.8";
    ASSERT_EQ(RunCli(base + a + " -o " + (dir / "a.exr").string()).code, 0);
    ASSERT_EQ(RunCli(base + b + " --light-intensity 0.5 0.2 1 -o " + (dir / "b.exr").string()).code, 0);
    Result both = RunCli(base + a + " " + b + " --light-intensity 1 1 1 --light-intensity 0.5 0.2 1 -o " +
                         (dir / "ab.exr").string());
    ASSERT_EQ(both.code, 0) << both.out;
    EXPECT_NE(both.out.find("2 point light(s)"), std::string::npos) << both.out;
    auto ia = groomlight::capture::ReadImage(dir / "a.exr"), ib = groomlight::capture::ReadImage(dir / "b.exr"),
         iab = groomlight::capture::ReadImage(dir / "ab.exr");
    ASSERT_TRUE(ia.ok() && ib.ok() && iab.ok());
    ASSERT_EQ(ia->pixels.size(), iab->pixels.size());
    double worst = 0, peak = 0;
    for (size_t i = 0; i < iab->pixels.size(); ++i) {
        if (i % 4 == 3) continue;  // alpha
        worst = std::max(worst, std::abs(double(iab->pixels[i]) - ia->pixels[i] - ib->pixels[i]));
        peak = std::max(peak, double(iab->pixels[i]));
    }
    EXPECT_GT(peak, 0);
    EXPECT_LE(worst, 1e-5 * peak);
    Result mismatch = RunCli(base + a + " " + b +
                             " --light-intensity 1 1 1 --light-intensity 1 1 1 --light-intensity 1 1 1 -o x.exr");
    EXPECT_EQ(mismatch.code, 2) << mismatch.out;
    EXPECT_NE(mismatch.out.find("--light-intensity"), std::string::npos) << mismatch.out;

    Result turn =
        RunCli(base + a + " --turntable 3 -o " + (dir / "t.exr").string() + " --png " + (dir / "t_%02d.png").string());
    ASSERT_EQ(turn.code, 0) << turn.out;
    for (const char* f : {"t_0000.exr", "t_0001.exr", "t_0002.exr", "t_00.png", "t_01.png", "t_02.png"})
        EXPECT_TRUE(std::filesystem::exists(dir / f)) << f;
    auto t0 = groomlight::capture::ReadImage(dir / "t_0000.exr"),
         t1 = groomlight::capture::ReadImage(dir / "t_0001.exr");
    ASSERT_TRUE(t0.ok() && t1.ok());
    EXPECT_EQ(t0->pixels, ia->pixels);
    EXPECT_NE(t1->pixels, t0->pixels);
}

// The MP4 of a turntable, through Debian's ffmpeg when it is installed (the issue asks for it
// only where present); without ffmpeg the command says so and keeps the PNG frames.
TEST(Cli, TurntableMp4WhenFfmpegIsInstalled) {
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli" / "mp4";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    Result r = RunCli("render --quiet --strands " + kData +
                      "/sintel/sintel_hair_16pt.tfx --width 32 --height 32 --spp 1 --bounces 1 "
                      "--eye 0.25 1.62 0.45 --target 0 1.55 0 --turntable 4 -o " +
                      (dir / "t.exr").string() + " --mp4 " + (dir / "t.mp4").string());
    ASSERT_EQ(r.code, 0) << r.out;
    for (const char* f : {"t_0000.png", "t_0003.png"}) EXPECT_TRUE(std::filesystem::exists(dir / f)) << f;
    if (std::system("command -v ffmpeg > /dev/null 2>&1") != 0) {
        EXPECT_NE(r.out.find("ffmpeg is not installed"), std::string::npos) << r.out;
        GTEST_SKIP() << "ffmpeg is not installed: the PNG frames were checked, not the MP4";
    }
    ASSERT_TRUE(std::filesystem::exists(dir / "t.mp4")) << r.out;
    EXPECT_GT(std::filesystem::file_size(dir / "t.mp4"), 500u);
    EXPECT_NE(r.out.find("4 frames at 24 fps"), std::string::npos) << r.out;
}

}  // namespace

namespace {

// CI's capture: the tiny preset, generated by the CLI and checked by the CLI.
TEST(Cli, SynthTinyThenCaptureCheck) {
    auto dir = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli" / "synth_tiny";
    Result r = RunCli("synth --preset tiny --overwrite --out " + dir.string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("noise floor"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("camera 4/4"), std::string::npos) << "progress per camera: " << r.out;
    Result check = RunCli("capture check --json " + dir.string());
    ASSERT_EQ(check.code, 0) << check.out;
    auto j = nlohmann::json::parse(check.out);
    EXPECT_TRUE(j["valid"].get<bool>());
    EXPECT_EQ(j["frames"].get<int>(), 32);
    EXPECT_TRUE(std::filesystem::exists(dir / "preview/contact_sheet.png"));
    // Refuses to overwrite without --overwrite, and names a bad override.
    Result again = RunCli("synth --preset tiny --out " + dir.string());
    EXPECT_NE(again.code, 0);
    EXPECT_NE(again.out.find("--overwrite"), std::string::npos) << again.out;
    Result bad = RunCli("synth --preset tiny --set rig/lamps=3 --out " + (dir.string() + "_bad"));
    EXPECT_EQ(bad.code, 2) << bad.out;
    EXPECT_NE(bad.out.find("/rig/lamps"), std::string::npos) << bad.out;
}

}  // namespace

namespace {

// The page in a real browser (chromium, headless; deploy/install_deps.sh installs it): it loads
// without a console or network error, its DOM holds every image and chart, and its screenshot
// is not blank.
void ExpectPageRendersInChromium(const std::filesystem::path& html, size_t images) {
    ASSERT_EQ(RunShell("command -v chromium >/dev/null").code, 0)
        << "chromium is not installed: deploy/install_deps.sh";
    const std::filesystem::path shot = html.parent_path() / "screenshot.png";
    const std::string browser =
        "chromium --headless --no-sandbox --disable-gpu --hide-scrollbars "
        "--enable-logging=stderr --window-size=1280,2400 ";
    Result dom = RunShell(browser + "--dump-dom file://" + std::filesystem::absolute(html).string() + " 2>&1");
    ASSERT_EQ(dom.code, 0) << dom.out;
    for (const char* error : {"net::ERR_", "Uncaught", "Not allowed to load", "CONSOLE"})
        EXPECT_EQ(dom.out.find(error), std::string::npos) << error << " in: " << dom.out.substr(0, 2000);
    size_t imgs = 0, svgs = 0;
    for (size_t at = dom.out.find("<img"); at != std::string::npos; at = dom.out.find("<img", at + 1)) ++imgs;
    for (size_t at = dom.out.find("<svg"); at != std::string::npos; at = dom.out.find("<svg", at + 1)) ++svgs;
    EXPECT_EQ(imgs, images);
    EXPECT_GE(svgs, 4u) << "loss, validation, stage-2 solve and speed/accuracy charts";
    Result png = RunShell(browser + "--screenshot=" + shot.string() + " file://" +
                          std::filesystem::absolute(html).string() + " 2>&1");
    ASSERT_EQ(png.code, 0) << png.out;
    auto image = groomlight::capture::ReadImage(shot);
    ASSERT_TRUE(image.ok()) << image.status();
    EXPECT_EQ(image->width, 1280);
    const auto [lo, hi] = std::minmax_element(image->pixels.begin(), image->pixels.end());
    EXPECT_GT(*hi - *lo, 0.5f) << "a blank screenshot";
}

// `report` on a fitted bundle: its page holds eval's numbers (each cell tagged with its JSON
// pointer in `eval --json` and its exact value), its images decode, and it records the fit's
// curves.
void ExpectReportAgreesWithEval(const std::filesystem::path& cap, const std::filesystem::path& assets,
                                const std::filesystem::path& out, const nlohmann::json& eval) {
    std::filesystem::remove_all(out);
    Result r = RunCliStdout("report --capture " + cap.string() + " --assets " + assets.string() +
                            " --spp 4 --quiet --sheet-frames 3 --json -o " + out.string());
    ASSERT_EQ(r.code, 0) << r.out;
    const std::vector<nlohmann::json> lines = JsonLines(r.out);
    ASSERT_EQ(lines.size(), 1u) << r.out;
    nlohmann::json scored = lines[0]["eval"], expected = eval;
    scored.erase("seconds");
    expected.erase("seconds");
    EXPECT_EQ(scored, expected) << "report scores as eval does";
    ASSERT_EQ(lines[0]["images"].size(), 9u);
    for (const auto& png : lines[0]["images"]) {
        auto image = groomlight::capture::ReadImage(png.get<std::string>());
        EXPECT_TRUE(image.ok()) << png;
    }
    std::ifstream in(out / "report.html");
    const std::string page((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::regex cell("data-eval='([^']+)' data-value='([^']+)'");
    int checked = 0;
    for (auto it = std::sregex_iterator(page.begin(), page.end(), cell); it != std::sregex_iterator(); ++it) {
        const nlohmann::json& want = eval.at(nlohmann::json::json_pointer((*it)[1].str()));
        const std::string value = (*it)[2].str();
        if (want.is_null()) EXPECT_EQ(value, "null") << (*it)[1];
        else EXPECT_EQ(std::stod(value), want.get<double>()) << (*it)[1];
        ++checked;
    }
    EXPECT_GE(checked, 9 + 5 * int(eval["frames"].size())) << "the means and every frame's scores";
    EXPECT_EQ(page.find("src='images/"), std::string::npos) << "every image inlined";
    EXPECT_NE(page.find("data:image/png;base64,"), std::string::npos);
    EXPECT_NE(page.find("stage 1: batch loss"), std::string::npos);
    EXPECT_EQ(page.find("records no curves"), std::string::npos);
    EXPECT_NE(page.find("stage 2: the chosen residual"), std::string::npos);
    const auto doc = nlohmann::json::parse(std::ifstream(assets / "appearance.json"));
    EXPECT_EQ(doc["curves"]["stage1"]["batch_loss"]["values"].size(), doc["provenance"]["iterations"].get<size_t>());
    ExpectPageRendersInChromium(out / "report.html", 9);
}

// `fit --variant full` says which model it kept and every candidate's held-back score, the bundle
// records them (each absorption resolution), and `report` shows them.
TEST(Cli, TheModelSelectionIsPrintedRecordedAndReported) {
    auto root = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli";
    auto cap = root / "select_tiny", assets = root / "select_tiny_assets", config = root / "select_fit.json";
    ASSERT_EQ(RunCli("synth --preset tiny --quiet --overwrite --set render/train_spp=2 --set render/truth_spp=4 "
                     "--out " +
                     cap.string())
                  .code,
              0);
    std::filesystem::remove_all(assets);
    std::ofstream(config) << R"({"iterations": 6, "cache_spp": 2, "refresh_every": 50, "select_bounces": false,
                                 "sigma_volume": [2, 4, 4], "selection_spp": 4, "heldout_spp": 4})";
    Result fitted =
        RunCli("fit --local " + cap.string() + " -o " + assets.string() + " --stage 1 --config " + config.string());
    ASSERT_EQ(fitted.code, 0) << fitted.out;
    EXPECT_NE(fitted.out.find("fit 5 of 5 (the chosen model"), std::string::npos) << fitted.out;
    const std::regex line(
        "absorption (homogeneous|volume [0-9x]+): [0-9.-]+ dB homogeneous, [0-9.-]+ dB 1x2x2, "
        "[0-9.-]+ dB 2x4x4, on [0-9]+ held-back frames");
    EXPECT_TRUE(std::regex_search(fitted.out, line)) << fitted.out;
    const auto doc = nlohmann::json::parse(std::ifstream(assets / "appearance.json"));
    const nlohmann::json& absorption = doc.at("absorption");
    ASSERT_EQ(absorption.at("resolutions").size(), 2u) << absorption;
    EXPECT_EQ(absorption["resolutions"][0]["size"], nlohmann::json({1, 2, 2}));
    EXPECT_EQ(absorption["resolutions"][1]["size"], nlohmann::json({2, 4, 4}));
    EXPECT_TRUE(absorption["resolutions"][1]["heldback_psnr_db"].is_number());
    EXPECT_EQ(absorption.contains("volume_size"), absorption.at("volume_kept").get<bool>());
    // The bundle's volume is the kept one: one texel when homogeneous won.
    const nlohmann::json& sigma = doc.at("stage1").at("sigma_a").at("size");
    const nlohmann::json kept_size = absorption.value("volume_size", nlohmann::json({1, 1, 1}));
    EXPECT_EQ(nlohmann::json({sigma.at("layers"), sigma.at("height"), sigma.at("width")}), kept_size) << sigma;
    Result r = RunCliStdout("report --capture " + cap.string() + " --assets " + assets.string() +
                            " --spp 2 --quiet --sheet-frames 1 -o " + (root / "select_report").string());
    ASSERT_EQ(r.code, 0) << r.out;
    std::ifstream in(root / "select_report" / "report.html");
    const std::string page((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_TRUE(std::regex_search(page, std::regex("dB volume 1x2x2, [0-9.]+ dB volume 2x4x4, a step up needs")))
        << "the report's absorption row";
}

// The local fitting path end to end: synth -> fit --local -> render --assets.
TEST(Cli, FitLocalThenRenderWithTheAssets) {
    auto root = std::filesystem::path(GROOMLIGHT_TEST_OUTPUT) / "cli";
    auto cap = root / "fit_tiny", assets = root / "fit_tiny_assets";
    Result s =
        RunCli("synth --preset tiny --quiet --overwrite --set render/train_spp=4 --set render/truth_spp=8 --out " +
               cap.string());
    ASSERT_EQ(s.code, 0) << s.out;
    std::filesystem::remove_all(assets);
    Result fitted =
        RunCli("fit --local " + cap.string() + " -o " + assets.string() + " --iterations 30 --variant nocorr");
    ASSERT_EQ(fitted.code, 0) << fitted.out;
    EXPECT_NE(fitted.out.find("stage 1 ["), std::string::npos) << "progress bar: " << fitted.out;
    EXPECT_NE(fitted.out.find("held-out PSNR"), std::string::npos) << fitted.out;
    for (const char* file : {"appearance.json", "sigma_a.exr", "rotation.exr", "stage1.ckpt"})
        EXPECT_TRUE(std::filesystem::exists(assets / file)) << file;
    Result r = RunCli("render --capture " + cap.string() + " --camera cam00 --assets " + assets.string() +
                      " --spp 4 --quiet -o " + (root / "fit_tiny.exr").string());
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(std::filesystem::exists(root / "fit_tiny.exr"));
    // The capture's strands given as another groom (the same topology) render exactly as the
    // capture's own.
    Result same =
        RunCli("render --capture " + cap.string() + " --camera cam00 --assets " + assets.string() + " --strands " +
               (cap / "hair.hair").string() + " --spp 4 --quiet -o " + (root / "fit_tiny_same.exr").string());
    ASSERT_EQ(same.code, 0) << same.out;
    auto own = groomlight::capture::ReadImage(root / "fit_tiny.exr"),
         given = groomlight::capture::ReadImage(root / "fit_tiny_same.exr");
    ASSERT_TRUE(own.ok() && given.ok());
    EXPECT_EQ(own->pixels, given->pixels);
    // A strand sequence: every frame rendered, numbered like its file.
    std::filesystem::create_directories(root / "frames");
    for (const char* name : {"0000.data", "0001.data"})
        ASSERT_EQ(
            RunCli("strands convert " + (cap / "hair.hair").string() + " " + (root / "frames" / name).string()).code,
            0);
    Result seq =
        RunCli("render --capture " + cap.string() + " --camera cam00 --assets " + assets.string() + " --strands '" +
               (root / "frames").string() + "/%04d.data' --spp 4 --quiet -o " + (root / "seq.exr").string());
    ASSERT_EQ(seq.code, 0) << seq.out;
    for (const char* file : {"seq_0000.exr", "seq_0001.exr"}) {
        auto frame = groomlight::capture::ReadImage(root / file);
        ASSERT_TRUE(frame.ok()) << file;
        EXPECT_EQ(frame->pixels, own->pixels) << file;
    }
    EXPECT_FALSE(std::filesystem::exists(root / "seq_0002.exr"));
    // An identity edit round-trips the bundle: volumes and residual exact, globals to 1e-12
    // (their JSON text goes through the parameters' transforms). The original is never written.
    std::filesystem::remove_all(root / "edit_same");
    Result id = RunCli("edit --assets " + assets.string() + " -o " + (root / "edit_same").string());
    ASSERT_EQ(id.code, 0) << id.out;
    for (const char* f : {"sigma_a.exr", "rotation.exr"}) {
        auto x = groomlight::capture::ReadImage(assets / f), y = groomlight::capture::ReadImage(root / "edit_same" / f);
        ASSERT_TRUE(x.ok() && y.ok()) << f;
        EXPECT_EQ(x->pixels, y->pixels) << f;
    }
    auto read_json = [](const std::filesystem::path& p) {
        std::ifstream in(p);
        return nlohmann::json::parse(in);
    };
    nlohmann::json orig = read_json(assets / "appearance.json"),
                   round = read_json(root / "edit_same" / "appearance.json");
    for (const char* k : {"beta_m", "beta_n", "alpha_degrees", "eta"})
        EXPECT_NEAR(double(round["stage1"][k]), double(orig["stage1"][k]), 1e-12) << k;
    EXPECT_EQ(RunCli("edit --assets " + assets.string() + " -o " + assets.string()).code, 2);
    // A parameter edit: that parameter, and a different render.
    std::filesystem::remove_all(root / "edit_bm");
    Result bm = RunCli("edit --assets " + assets.string() + " -o " + (root / "edit_bm").string() +
                       " --set beta_m=0.2 --residual drop");
    ASSERT_EQ(bm.code, 0) << bm.out;
    nlohmann::json edited = read_json(root / "edit_bm" / "appearance.json");
    EXPECT_NEAR(double(edited["stage1"]["beta_m"]), 0.2, 1e-12);
    EXPECT_NEAR(double(edited["stage1"]["beta_n"]), double(orig["stage1"]["beta_n"]), 1e-12);
    Result rbm = RunCli("render --capture " + cap.string() + " --camera cam00 --assets " + (root / "edit_bm").string() +
                        " --spp 4 --quiet -o " + (root / "fit_tiny_bm.exr").string());
    ASSERT_EQ(rbm.code, 0) << rbm.out;
    auto ibm = groomlight::capture::ReadImage(root / "fit_tiny_bm.exr");
    ASSERT_TRUE(ibm.ok());
    EXPECT_NE(ibm->pixels, own->pixels);
    // A strand-selection recolour: kept per strand in the bundle, rendered, carried by later edits.
    std::filesystem::remove_all(root / "edit_ids");
    std::filesystem::remove_all(root / "edit_ids_again");
    Result ids = RunCli("edit --assets " + assets.string() + " -o " + (root / "edit_ids").string() +
                        " --strand-ids 0-40 --rgb 0.9 0.2 0.1 --capture " + cap.string());
    ASSERT_EQ(ids.code, 0) << ids.out;
    EXPECT_NE(ids.out.find("41 strands selected"), std::string::npos) << ids.out;
    EXPECT_TRUE(std::filesystem::exists(root / "edit_ids" / "strand_absorption.json"));
    Result rids = RunCli("render --capture " + cap.string() + " --camera cam00 --assets " +
                         (root / "edit_ids").string() + " --spp 4 --quiet -o " + (root / "fit_tiny_ids.exr").string());
    ASSERT_EQ(rids.code, 0) << rids.out;
    auto iids = groomlight::capture::ReadImage(root / "fit_tiny_ids.exr");
    ASSERT_TRUE(iids.ok());
    EXPECT_NE(iids->pixels, own->pixels);
    ASSERT_EQ(
        RunCli("edit --assets " + (root / "edit_ids").string() + " -o " + (root / "edit_ids_again").string()).code, 0);
    EXPECT_TRUE(std::filesystem::exists(root / "edit_ids_again" / "strand_absorption.json"));
    EXPECT_EQ(RunCli("edit --assets " + assets.string() + " -o " + (root / "edit_bad").string() +
                     " --strand-ids 0-5 --capture " + cap.string())
                  .code,
              2);
    Result edit_json = RunCliStdout("edit --assets " + assets.string() + " -o " + (root / "edit_json").string() +
                                    " --scale beta_n=1.1 --json");
    ASSERT_EQ(edit_json.code, 0) << edit_json.out;
    ASSERT_EQ(JsonLines(edit_json.out).size(), 1u) << edit_json.out;
    EXPECT_NEAR(JsonLines(edit_json.out)[0]["beta_n"].get<double>(), 1.1 * double(orig["stage1"]["beta_n"]), 1e-9);
    Result export_json = RunCliStdout("export pbrt --assets " + assets.string() + " --capture " + cap.string() +
                                      " --json -o " + (root / "pbrt_json" / "tiny.pbrt").string());
    ASSERT_EQ(export_json.code, 0) << export_json.out;
    ASSERT_EQ(JsonLines(export_json.out).size(), 1u) << export_json.out;
    EXPECT_EQ(JsonLines(export_json.out)[0]["files"].size(), 3u);
    // pbrt-v4 export of the fit (its grammar is tested in core/pbrt): one curve per strand.
    Result e = RunCli("export pbrt --assets " + assets.string() + " --capture " + cap.string() + " --materials 3 -o " +
                      (root / "pbrt" / "tiny.pbrt").string());
    ASSERT_EQ(e.code, 0) << e.out;
    for (const char* file : {"tiny.pbrt", "tiny_sigma_a.exr", "tiny_rotation.exr"})
        EXPECT_TRUE(std::filesystem::exists(root / "pbrt" / file)) << file;
    std::ifstream scene(root / "pbrt" / "tiny.pbrt");
    size_t curves = 0, materials = 0;
    for (std::string line; std::getline(scene, line);) {
        curves += line.rfind("Shape \"curve\"", 0) == 0;
        materials += line.rfind("MakeNamedMaterial", 0) == 0;
    }
    EXPECT_NE(e.out.find(std::to_string(curves) + " strands"), std::string::npos) << e.out;
    EXPECT_GT(curves, 0u);
    EXPECT_GE(materials, 1u);
    EXPECT_LE(materials, 3u);
    // eval: the held-out frames scored beside their floors, as JSON and as a table.
    Result ev = RunCli("eval --capture " + cap.string() + " --assets " + assets.string() + " --spp 4 --quiet --json");
    ASSERT_EQ(ev.code, 0) << ev.out;
    nlohmann::json report = nlohmann::json::parse(ev.out.substr(ev.out.find('{')));
    EXPECT_EQ(report["format"], "groomlight.eval/1");
    EXPECT_GT(report["frames"].size(), 0u);
    EXPECT_TRUE(report["frames"][0].contains("truth_floor"));
    EXPECT_GT(double(report["mean"]["score"]["psnr_db"]), 10.0);
    ExpectReportAgreesWithEval(cap, assets, root / "report", report);
    Result table =
        RunCli("eval --capture " + cap.string() + " --assets " + (root / "edit_bm").string() + " --spp 4 --quiet");
    ASSERT_EQ(table.code, 0) << table.out;
    EXPECT_NE(table.out.find("floor: truth"), std::string::npos) << table.out;
    EXPECT_EQ(RunCli("eval --capture " + cap.string() + " --assets " + assets.string() + " --split held").code, 2);
    Result bad = RunCli("fit --local " + cap.string() + " -o " + assets.string() + " --variant best");
    EXPECT_EQ(bad.code, 2) << bad.out;
    EXPECT_NE(bad.out.find("--variant: best not in {orig,nocorr,full}"), std::string::npos) << bad.out;
}

}  // namespace
