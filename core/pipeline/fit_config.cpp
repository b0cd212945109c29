#include "core/pipeline/fit_config.h"

#include <algorithm>
#include <cctype>
#include <functional>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/json_limits.h"
#include "core/base/strings.h"

namespace groomlight::pipeline {
namespace {

using nlohmann::json;
using S1 = stage1::Stage1Options;
using S2 = stage2::Stage2Options;
using Res = ClusterResources;

// One key of FIT.json: how it is read into the options and written back from them, so that
// the file's keys are listed once (reading, and the full configuration a bundle records).
template <typename Options>
struct Field {
    const char* key;
    std::function<Status(const json&, Options&)> read;  ///< may throw json::exception on a wrong type
    std::function<json(const Options&)> write;
};

// The closed range a number, or each number of a list, must lie in.
struct Range {
    double lo, hi;
};

// Fails unless `v` is a number of T's kind inside `r` (each element, for a list).
template <typename T>
Status CheckNumbers(const json& v, Range r) {
    if constexpr (std::is_same_v<T, bool>) {
        return Status();  // the type is checked by the read
    } else if constexpr (std::is_arithmetic_v<T>) {
        if (!v.is_number()) return absl::InvalidArgumentError("must be a number");
        if (std::is_integral_v<T> && !v.is_number_integer()) return absl::InvalidArgumentError("must be an integer");
        const double x = v.get<double>();
        if (!(x >= r.lo && x <= r.hi))
            return absl::InvalidArgumentError(StrCat("must be in [", r.lo, ", ", r.hi, "], found ", v.dump()));
        return Status();
    } else {
        if (!v.is_array() || v.empty() || v.size() > 64)
            return absl::InvalidArgumentError("must be a list of 1 to 64 numbers");
        for (size_t i = 0; i < v.size(); ++i) {
            Status s = CheckNumbers<typename T::value_type>(v[i], r);
            if (!s.ok()) return absl::InvalidArgumentError(StrCat("element ", i, " ", s.message()));
        }
        return Status();
    }
}

// A field stored as is, after a check of its range; `get` returns the member (for const and
// mutable options alike).
template <typename Options, typename Get>
Field<Options> Plain(const char* key, Get get, Range range) {
    using T = std::decay_t<decltype(get(std::declval<Options&>()))>;
    return {key,
            [get, range](const json& v, Options& o) {
                GROOMLIGHT_RETURN_IF_ERROR(CheckNumbers<T>(v, range));
                get(o) = v.get<T>();
                return Status();
            },
            [get](const Options& o) { return json(get(o)); }};
}
#define GROOMLIGHT_FIELD(Options, name, lo, hi) \
    Plain<Options>(                             \
        #name, [](auto& o) -> auto& { return o.name; }, Range{lo, hi})
#define GROOMLIGHT_FLAG(Options, name) GROOMLIGHT_FIELD(Options, name, 0, 1)

// A field written as one of a few names.
template <typename Options, typename E>
Field<Options> Choice(const char* key, E Options::*member, std::vector<std::pair<std::string, E>> names) {
    auto read = [=](const json& v, Options& o) -> Status {
        const std::string name = v.get<std::string>();
        for (const auto& [n, e] : names)
            if (n == name) {
                o.*member = e;
                return Status();
            }
        std::string all;
        for (const auto& [n, e] : names) all += (all.empty() ? "\"" : ", \"") + n + "\"";
        return absl::InvalidArgumentError(StrCat("must be one of ", all));
    };
    auto write = [=](const Options& o) {
        for (const auto& [n, e] : names)
            if (o.*member == e) return json(n);
        return json(nullptr);
    };
    return {key, read, write};
}

// A volume size as [layers, height, width], each side and the texel count bounded: the fit
// allocates per texel per cached path.
Field<S1> Volume(const char* key, stage1::VolumeSize S1::*member) {
    return {key,
            [member](const json& v, S1& o) {
                if (!v.is_array() || v.size() != 3)
                    return absl::InvalidArgumentError("must be [layers, height, width]");
                GROOMLIGHT_RETURN_IF_ERROR(CheckNumbers<std::vector<int>>(v, Range{1, kMaxVolumeSide}));
                const double texels = v[0].get<double>() * v[1].get<double>() * v[2].get<double>();
                if (texels > kMaxVolumeTexels)
                    return absl::InvalidArgumentError(
                        StrCat("has ", texels, " texels, over the limit of ", kMaxVolumeTexels));
                (o.*member).layers = v[0];
                (o.*member).height = v[1];
                (o.*member).width = v[2];
                return Status();
            },
            [member](const S1& o) {
                return json{(o.*member).layers, (o.*member).height, (o.*member).width};
            }};
}

// An RGB (or xyz) value as [a, b, c].
template <typename Options>
Field<Options> Triple(const char* key, Vec3d Options::*member, Range range) {
    return {key,
            [member, range](const json& v, Options& o) {
                if (!v.is_array() || v.size() != 3) return absl::InvalidArgumentError("must be [a, b, c]");
                GROOMLIGHT_RETURN_IF_ERROR(CheckNumbers<std::vector<double>>(v, range));
                for (size_t c = 0; c < 3; ++c) (o.*member)[c] = v.at(c).get<double>();
                return Status();
            },
            [member](const Options& o) {
                return json{(o.*member).x, (o.*member).y, (o.*member).z};
            }};
}

// A short name of the characters in `allowed` (besides letters and digits): what reaches a
// scheduler's command line.
template <typename Options>
Field<Options> Word(const char* key, std::string Options::*member, const std::string& allowed) {
    return {key,
            [member, allowed](const json& v, Options& o) {
                const std::string text = v.get<std::string>();
                const bool ok =
                    text.size() <= 64 && std::all_of(text.begin(), text.end(), [&](char c) {
                        return std::isalnum(static_cast<unsigned char>(c)) || allowed.find(c) != allowed.npos;
                    });
                if (!ok)
                    return absl::InvalidArgumentError(
                        StrCat("must be at most 64 letters, digits or '", allowed, "', found ", v.dump()));
                o.*member = text;
                return Status();
            },
            [member](const Options& o) { return json(o.*member); }};
}

// The variants by the names stage 1 gives them.
std::vector<std::pair<std::string, stage1::Variant>> VariantChoices() {
    std::vector<std::pair<std::string, stage1::Variant>> out;
    for (stage1::Variant v : stage1::kVariants) out.push_back({stage1::VariantName(v), v});
    return out;
}

constexpr double kSeedMax = 1.8e19;  // any uint64 seed

// Every key with its range: wide enough for any sensible fit, narrow enough that no value makes
// a worker allocate or loop without bound (the admission estimate bounds their products).
const std::vector<Field<S1>>& Stage1Fields() {
    using P = stage1::Stage1Params;
    constexpr double kLrMax = 10, kWeightMax = 1e6;
    static const std::vector<Field<S1>> fields = {
        Choice<S1, stage1::Variant>("variant", &S1::variant, VariantChoices()),
        GROOMLIGHT_FIELD(S1, iterations, 1, 100000),
        GROOMLIGHT_FIELD(S1, batch, 1, 4096),
        GROOMLIGHT_FIELD(S1, batch_cameras, 1, 4096),
        GROOMLIGHT_FIELD(S1, average_from, 0, 1),
        Choice<S1, stage1::LossKind>("loss", &S1::loss, {{"l1", stage1::LossKind::kL1}, {"l2", stage1::LossKind::kL2}}),
        Volume("sigma_volume", &S1::sigma_volume),
        Volume("rotation_volume", &S1::rotation_volume),
        GROOMLIGHT_FIELD(S1, max_rotation_degrees, 0, 90),
        GROOMLIGHT_FIELD(S1, lr_globals, 0, kLrMax),
        GROOMLIGHT_FIELD(S1, lr_sigma, 0, kLrMax),
        GROOMLIGHT_FIELD(S1, lr_rotation, 0, kLrMax),
        GROOMLIGHT_FIELD(S1, lr_gains, 0, kLrMax),
        GROOMLIGHT_FIELD(S1, lr_head_albedo, 0, kLrMax),
        GROOMLIGHT_FIELD(S1, final_lr_fraction, 0, 1),
        GROOMLIGHT_FIELD(S1, smooth_sigma, 0, kWeightMax),
        GROOMLIGHT_FIELD(S1, smooth_rotation, 0, kWeightMax),
        GROOMLIGHT_FIELD(S1, cache_spp, 1, kMaxSamplesPerPixel),
        GROOMLIGHT_FIELD(S1, tail_cache_spp, 0, kMaxSamplesPerPixel),
        GROOMLIGHT_FIELD(S1, refresh_every, 0, 100000),
        GROOMLIGHT_FIELD(S1, refresh_spread, 0, 100),
        GROOMLIGHT_FLAG(S1, retrace_every_iteration),
        GROOMLIGHT_FIELD(S1, validate_every, 0, 100000),
        GROOMLIGHT_FIELD(S1, patience, 0, 100000),
        GROOMLIGHT_FIELD(S1, checkpoint_every, 0, 100000),
        GROOMLIGHT_FIELD(S1, seed, 0, kSeedMax),
        GROOMLIGHT_FIELD(S1, bounces, 1, kMaxBounces),
        GROOMLIGHT_FIELD(S1, rr_depth, 0, kMaxBounces),
        // The start must lie inside the parameters' open ranges (their reparameterisations).
        GROOMLIGHT_FIELD(S1, start_beta_m, P::kBetaMin + 1e-3, P::kBetaMax - 1e-3),
        GROOMLIGHT_FIELD(S1, start_beta_n, P::kBetaMin + 1e-3, P::kBetaMax - 1e-3),
        GROOMLIGHT_FIELD(S1, start_alpha, -P::kAlphaMax + 1e-3, P::kAlphaMax - 1e-3),
        GROOMLIGHT_FIELD(S1, start_eta, P::kEtaMin + 1e-3, P::kEtaMax - 1e-3),
        Triple<S1>("start_sigma_a", &S1::start_sigma_a, Range{1e-4, 100}),
        Triple<S1>("start_head_albedo", &S1::start_head_albedo, Range{P::kAlbedoMin + 1e-3, P::kAlbedoMax - 1e-3}),
        GROOMLIGHT_FLAG(S1, select_bounces),
        GROOMLIGHT_FIELD(S1, bounce_candidates, 1, kMaxBounces),
        GROOMLIGHT_FIELD(S1, bounce_tolerance, 0, 0.999),
        GROOMLIGHT_FIELD(S1, bounce_spp, 1, kMaxSamplesPerPixel),
        GROOMLIGHT_FIELD(S1, heldout_spp, 0, kMaxSamplesPerPixel),
        GROOMLIGHT_FLAG(S1, select_correctives),
        GROOMLIGHT_FLAG(S1, select_volume),
        GROOMLIGHT_FIELD(S1, volume_levels, 1, 6),
        GROOMLIGHT_FLAG(S1, use_back_lit),
        GROOMLIGHT_FIELD(S1, selection_light_every, 2, 100000),  // 1 would hold back every light
        GROOMLIGHT_FIELD(S1, selection_spp, 1, kMaxSamplesPerPixel),
        GROOMLIGHT_FIELD(S1, corrective_tolerance_db, 0, 100),
    };
    return fields;
}

const std::vector<Field<S2>>& Stage2Fields() {
    constexpr double kMaxAnchors = 64;
    static const std::vector<Field<S2>> fields = {
        GROOMLIGHT_FLAG(S2, select),
        GROOMLIGHT_FIELD(S2, view_degrees, 0, 3),
        GROOMLIGHT_FIELD(S2, light_degrees, 0, 3),
        GROOMLIGHT_FIELD(S2, anchor_counts, 1, kMaxAnchors),
        GROOMLIGHT_FIELD(S2, strand_fractions, 1e-3, 1),
        Plain<S2>(
            "view_degree", [](auto& o) -> auto& { return o.model.view_degree; }, Range{0, 3}),
        Plain<S2>(
            "light_degree", [](auto& o) -> auto& { return o.model.light_degree; }, Range{0, 3}),
        Plain<S2>(
            "anchors", [](auto& o) -> auto& { return o.model.anchors; }, Range{1, kMaxAnchors}),
        Plain<S2>(
            "strand_fraction", [](auto& o) -> auto& { return o.model.strand_fraction; }, Range{1e-3, 1}),
        Plain<S2>(
            "segments", [](auto& o) -> auto& { return o.model.segments; }, Range{1, 64}),
        GROOMLIGHT_FIELD(S2, tolerance_db, 0, 100),
        GROOMLIGHT_FIELD(S2, min_gain_db, -100, 100),
        GROOMLIGHT_FIELD(S2, ridge, 0, 1e9),
        GROOMLIGHT_FIELD(S2, ridges, 0, 1e9),
        Choice<S2, stage2::Solver>("solver", &S2::solver,
                                   {{"cgls", stage2::Solver::kCgls}, {"adam", stage2::Solver::kAdam}}),
        GROOMLIGHT_FIELD(S2, block_preconditioner_limit, 0, double(uint64_t{1} << 31)),
        GROOMLIGHT_FIELD(S2, max_iterations, 1, 100000),
        GROOMLIGHT_FIELD(S2, patience, 1, 100000),
        GROOMLIGHT_FIELD(S2, validation_light_every, 2, 100000),
        GROOMLIGHT_FIELD(S2, validation_camera_every, 0, 100000),
        GROOMLIGHT_FIELD(S2, target_spp, 1, kMaxSamplesPerPixel),
        GROOMLIGHT_FIELD(S2, eval_spp, 1, kMaxSamplesPerPixel),
        GROOMLIGHT_FIELD(S2, seed, 0, kSeedMax),
        GROOMLIGHT_FLAG(S2, shadowed),
        GROOMLIGHT_FLAG(S2, whole_image),
        GROOMLIGHT_FIELD(S2, bounces, 1, kMaxBounces),
        GROOMLIGHT_FIELD(S2, rr_depth, 0, kMaxBounces),
    };
    return fields;
}
const std::vector<Field<Res>>& ResourceFields() {
    static const std::vector<Field<Res>> fields = {
        GROOMLIGHT_FIELD(Res, nodes, 1, 4096),
        GROOMLIGHT_FIELD(Res, tasks, 1, 65536),
        Word<Res>("partition", &Res::partition, "_-."),
        Word<Res>("time_limit", &Res::time_limit, ":-"),
    };
    return fields;
}
#undef GROOMLIGHT_FLAG
#undef GROOMLIGHT_FIELD

// Every key of `j` through `fields`; `prefix` is the JSON pointer of `j` ("" or "/stage2").
template <typename Options>
Status ApplyFields(const std::string& path, const std::string& prefix, const json& j,
                   const std::vector<Field<Options>>& fields, Options& o) {
    if (!j.is_object())
        return absl::InvalidArgumentError(
            StrCat("'", path, "': ", prefix.empty() ? "not a JSON object" : prefix + " must be an object"));
    for (auto it = j.begin(); it != j.end(); ++it) {
        const std::string& k = it.key();
        if (prefix.empty() && (k == "stage2" || k == "resources")) continue;
        auto f =
            std::find_if(fields.begin(), fields.end(), [&](const Field<Options>& field) { return k == field.key; });
        if (f == fields.end()) return absl::InvalidArgumentError(StrCat("'", path, "': unknown key ", prefix, "/", k));
        try {
            Status s = f->read(*it, o);
            if (!s.ok()) return absl::InvalidArgumentError(StrCat("'", path, "': ", prefix, "/", k, " ", s.message()));
        } catch (const json::exception& e) {
            return absl::InvalidArgumentError(StrCat("'", path, "': ", prefix, "/", k, ": ", e.what()));
        }
    }
    return Status();
}

template <typename Options>
json WriteFields(const std::vector<Field<Options>>& fields, const Options& o) {
    json j = json::object();
    for (const Field<Options>& f : fields) j[f.key] = f.write(o);
    return j;
}

}  // namespace

Status ApplyFitConfigText(const std::string& text, const std::string& source, FitConfig& config) {
    GROOMLIGHT_RETURN_IF_ERROR(CheckJsonNesting(text, StrCat("'", source, "'")));
    json j = json::parse(text, nullptr, false);
    if (j.is_discarded()) return absl::InvalidArgumentError(StrCat("'", source, "': not valid JSON"));
    GROOMLIGHT_RETURN_IF_ERROR(ApplyFields(source, "", j, Stage1Fields(), config.stage1));
    if (j.is_object() && j.contains("stage2"))
        GROOMLIGHT_RETURN_IF_ERROR(ApplyFields(source, "/stage2", j["stage2"], Stage2Fields(), config.stage2));
    if (j.is_object() && j.contains("resources"))
        GROOMLIGHT_RETURN_IF_ERROR(
            ApplyFields(source, "/resources", j["resources"], ResourceFields(), config.resources));
    if (config.resources.tasks < config.resources.nodes)
        return absl::InvalidArgumentError(StrCat("'", source, "': /resources/tasks (", config.resources.tasks,
                                                 ") must be at least /resources/nodes (", config.resources.nodes, ")"));
    return Status();
}

std::string FitConfigToJson(const FitConfig& config) {
    json j = WriteFields(Stage1Fields(), config.stage1);
    j["stage2"] = WriteFields(Stage2Fields(), config.stage2);
    return j.dump();
}

Status ApplyFitConfigFile(const std::filesystem::path& path, FitConfig& config) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path, kMaxFitConfigBytes));
    return ApplyFitConfigText(std::string(bytes.begin(), bytes.end()), path.string(), config);
}

}  // namespace groomlight::pipeline
