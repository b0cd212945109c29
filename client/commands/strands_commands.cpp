// groomlight strands info | convert
#include <iostream>

#include <nlohmann/json.hpp>

#include "client/commands/commands.h"
#include "core/geometry/strand_io.h"

namespace groomlight::cli {
namespace {

struct InfoArgs {
    std::string file;
    bool json = false;
    uint32_t ply_points = 0;
};

struct ConvertArgs {
    std::string in, out;
    bool json = false;
    double scale = 1.0;
    bool to_meters = false;
    uint32_t resample = 0;
    size_t subsample = 0;
    uint64_t seed = 1;
    uint32_t ply_points = 0;
};

int RunInfo(const InfoArgs& args) {
    geometry::StrandReadOptions options;
    options.ply_points_per_strand = args.ply_points;
    auto set = geometry::ReadStrands(args.file, options);
    if (!set.ok()) return ReportError(set.status());
    geometry::StrandStats st = geometry::ComputeStats(*set);
    if (args.json) {
        nlohmann::json j = {{"file", args.file},
                            {"strands", st.strands},
                            {"points", st.points},
                            {"min_points", st.min_points},
                            {"max_points", st.max_points},
                            {"bbox_min", {st.bbox_min.x, st.bbox_min.y, st.bbox_min.z}},
                            {"bbox_max", {st.bbox_max.x, st.bbox_max.y, st.bbox_max.z}},
                            {"mean_length", st.mean_length},
                            {"has_radius", !set->radius.empty()},
                            {"has_color", !set->color.empty()},
                            {"has_strand_uv", !set->strand_uv.empty()}};
        std::cout << j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";  // any bytes in names
    } else {
        std::cout << args.file << "\n"
                  << "  strands       " << st.strands << "\n"
                  << "  points        " << st.points << " (" << st.min_points << " to " << st.max_points
                  << " per strand)\n"
                  << "  bounding box  [" << st.bbox_min.x << ", " << st.bbox_min.y << ", " << st.bbox_min.z << "] .. ["
                  << st.bbox_max.x << ", " << st.bbox_max.y << ", " << st.bbox_max.z << "]\n"
                  << "  mean length   " << st.mean_length << " (file units)\n"
                  << "  per-point     radius " << (set->radius.empty() ? "no" : "yes") << ", colour "
                  << (set->color.empty() ? "no" : "yes") << "; strand UVs " << (set->strand_uv.empty() ? "no" : "yes")
                  << "\n";
    }
    return 0;
}

int RunConvert(const ConvertArgs& args) {
    geometry::StrandReadOptions options;
    options.ply_points_per_strand = args.ply_points;
    auto set = geometry::ReadStrands(args.in, options);
    if (!set.ok()) return ReportError(set.status());
    if (args.scale != 1.0) geometry::ScaleStrands(*set, args.scale);
    if (args.subsample) *set = geometry::SubsampleStrands(*set, args.subsample, args.seed);
    if (args.resample) {
        auto r = geometry::ResampleStrands(*set, args.resample);
        if (!r.ok()) return ReportError(r.status());
        *set = std::move(*r);
    }
    Status written = geometry::WriteStrands(*set, args.out);
    if (!written.ok()) return ReportError(written);
    if (args.json) {
        PrintJsonLine({{"wrote", args.out}, {"strands", set->num_strands()}, {"points", set->num_points()}});
        return 0;
    }
    std::cout << "wrote " << set->num_strands() << " strands, " << set->num_points() << " points to " << args.out
              << "\n";
    return 0;
}

}  // namespace

void AddStrandsCommands(CLI::App& app, Runner& run) {
    CLI::App* strands = app.add_subcommand("strands",
                                           "Inspect and convert strand files "
                                           "(.hair, .data, .tfx v3/v4, .ply)");
    strands->require_subcommand(1);

    auto info = std::make_shared<InfoArgs>();
    CLI::App* info_cmd = strands->add_subcommand("info", "Print counts, bounding box and mean length");
    info_cmd->add_option("FILE", info->file, "Strand file")->required();
    info_cmd->add_flag("--json", info->json,
                       "Print JSON (keys strands, points, min_points, "
                       "max_points, bbox_min, bbox_max, mean_length)");
    info_cmd->add_option("--ply-points-per-strand", info->ply_points,
                         "For PLY point clouds without strand/edge elements");
    info_cmd->callback([info, &run] { run = [info] { return RunInfo(*info); }; });

    auto conv = std::make_shared<ConvertArgs>();
    CLI::App* conv_cmd = strands->add_subcommand("convert",
                                                 "Convert between formats (by extension); "
                                                 "writes .hair, .data or .ply");
    conv_cmd->add_option("IN", conv->in, "Input strand file")->required();
    conv_cmd->add_option("OUT", conv->out, "Output strand file (.hair, .data, .ply)")->required();
    conv_cmd->add_option("--scale", conv->scale, "Multiply coordinates (and radii) by this factor")
        ->check(CLI::PositiveNumber);
    conv_cmd->add_option("--subsample", conv->subsample, "Keep this many strands, chosen from --seed");
    conv_cmd->add_option("--seed", conv->seed, "Seed for --subsample")->capture_default_str();
    conv_cmd->add_option("--resample", conv->resample, "Resample every strand to N points by arc length")
        ->check(CLI::Range(2u, 100000u));
    conv_cmd->add_option("--ply-points-per-strand", conv->ply_points,
                         "For PLY point clouds without strand/edge elements");
    conv_cmd->add_flag("--json", conv->json, "Print one JSON line (the file, strands, points) instead of text");
    conv_cmd->callback([conv, &run] { run = [conv] { return RunConvert(*conv); }; });
}

}  // namespace groomlight::cli
