#include "core/pipeline/fit_config.h"

#include <algorithm>
#include <fstream>
#include <functional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/base/strings.h"

namespace groomlight::pipeline {
namespace {

using nlohmann::json;
using S1 = stage1::Stage1Options;
using S2 = stage2::Stage2Options;

// One key of FIT.json: how it is read into the options and written back from them, so that
// the file's keys are listed once (reading, and the full configuration a bundle records).
template <typename Options>
struct Field {
    const char* key;
    std::function<Status(const json&, Options&)> read;  ///< may throw json::exception on a wrong type
    std::function<json(const Options&)> write;
};

// A field stored as is; `get` returns the member (for const and mutable options alike).
template <typename Options, typename Get>
Field<Options> Plain(const char* key, Get get) {
    using T = std::decay_t<decltype(get(std::declval<Options&>()))>;
    return {key,
            [get](const json& v, Options& o) {
                get(o) = v.get<T>();
                return Status();
            },
            [get](const Options& o) { return json(get(o)); }};
}
#define GROOMLIGHT_FIELD(Options, name) \
    Plain<Options>(                     \
        #name, [](auto& o) -> auto& { return o.name; })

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

// A volume size as [layers, height, width].
Field<S1> Volume(const char* key, stage1::VolumeSize S1::*member) {
    return {key,
            [member](const json& v, S1& o) {
                (o.*member).layers = v.at(0);
                (o.*member).height = v.at(1);
                (o.*member).width = v.at(2);
                return Status();
            },
            [member](const S1& o) {
                return json{(o.*member).layers, (o.*member).height, (o.*member).width};
            }};
}

// An RGB (or xyz) value as [a, b, c].
template <typename Options>
Field<Options> Triple(const char* key, Vec3d Options::*member) {
    return {key,
            [member](const json& v, Options& o) {
                if (!v.is_array() || v.size() != 3) return absl::InvalidArgumentError("must be [a, b, c]");
                for (size_t c = 0; c < 3; ++c) (o.*member)[c] = v.at(c).get<double>();
                return Status();
            },
            [member](const Options& o) {
                return json{(o.*member).x, (o.*member).y, (o.*member).z};
            }};
}

// The variants by the names stage 1 gives them.
std::vector<std::pair<std::string, stage1::Variant>> VariantChoices() {
    std::vector<std::pair<std::string, stage1::Variant>> out;
    for (stage1::Variant v : stage1::kVariants) out.push_back({stage1::VariantName(v), v});
    return out;
}

const std::vector<Field<S1>>& Stage1Fields() {
    static const std::vector<Field<S1>> fields = {
        Choice<S1, stage1::Variant>("variant", &S1::variant, VariantChoices()),
        GROOMLIGHT_FIELD(S1, iterations),
        GROOMLIGHT_FIELD(S1, batch),
        GROOMLIGHT_FIELD(S1, batch_cameras),
        GROOMLIGHT_FIELD(S1, average_from),
        Choice<S1, stage1::LossKind>("loss", &S1::loss, {{"l1", stage1::LossKind::kL1}, {"l2", stage1::LossKind::kL2}}),
        Volume("sigma_volume", &S1::sigma_volume),
        Volume("rotation_volume", &S1::rotation_volume),
        GROOMLIGHT_FIELD(S1, max_rotation_degrees),
        GROOMLIGHT_FIELD(S1, lr_globals),
        GROOMLIGHT_FIELD(S1, lr_sigma),
        GROOMLIGHT_FIELD(S1, lr_rotation),
        GROOMLIGHT_FIELD(S1, lr_gains),
        GROOMLIGHT_FIELD(S1, lr_head_albedo),
        GROOMLIGHT_FIELD(S1, final_lr_fraction),
        GROOMLIGHT_FIELD(S1, smooth_sigma),
        GROOMLIGHT_FIELD(S1, smooth_rotation),
        GROOMLIGHT_FIELD(S1, cache_spp),
        GROOMLIGHT_FIELD(S1, refresh_every),
        GROOMLIGHT_FIELD(S1, refresh_spread),
        GROOMLIGHT_FIELD(S1, retrace_every_iteration),
        GROOMLIGHT_FIELD(S1, validate_every),
        GROOMLIGHT_FIELD(S1, patience),
        GROOMLIGHT_FIELD(S1, checkpoint_every),
        GROOMLIGHT_FIELD(S1, seed),
        GROOMLIGHT_FIELD(S1, bounces),
        GROOMLIGHT_FIELD(S1, rr_depth),
        GROOMLIGHT_FIELD(S1, start_beta_m),
        GROOMLIGHT_FIELD(S1, start_beta_n),
        GROOMLIGHT_FIELD(S1, start_alpha),
        GROOMLIGHT_FIELD(S1, start_eta),
        Triple<S1>("start_sigma_a", &S1::start_sigma_a),
        Triple<S1>("start_head_albedo", &S1::start_head_albedo),
        GROOMLIGHT_FIELD(S1, select_bounces),
        GROOMLIGHT_FIELD(S1, bounce_candidates),
        GROOMLIGHT_FIELD(S1, bounce_tolerance),
        GROOMLIGHT_FIELD(S1, bounce_spp),
        GROOMLIGHT_FIELD(S1, heldout_spp),
        GROOMLIGHT_FIELD(S1, select_correctives),
        GROOMLIGHT_FIELD(S1, use_back_lit),
        GROOMLIGHT_FIELD(S1, selection_light_every),
        GROOMLIGHT_FIELD(S1, selection_spp),
        GROOMLIGHT_FIELD(S1, corrective_tolerance_db),
    };
    return fields;
}

const std::vector<Field<S2>>& Stage2Fields() {
    static const std::vector<Field<S2>> fields = {
        GROOMLIGHT_FIELD(S2, select),
        GROOMLIGHT_FIELD(S2, view_degrees),
        GROOMLIGHT_FIELD(S2, light_degrees),
        GROOMLIGHT_FIELD(S2, anchor_counts),
        GROOMLIGHT_FIELD(S2, strand_fractions),
        Plain<S2>(
            "view_degree", [](auto& o) -> auto& { return o.model.view_degree; }),
        Plain<S2>(
            "light_degree", [](auto& o) -> auto& { return o.model.light_degree; }),
        Plain<S2>(
            "anchors", [](auto& o) -> auto& { return o.model.anchors; }),
        Plain<S2>(
            "strand_fraction", [](auto& o) -> auto& { return o.model.strand_fraction; }),
        Plain<S2>(
            "segments", [](auto& o) -> auto& { return o.model.segments; }),
        GROOMLIGHT_FIELD(S2, tolerance_db),
        GROOMLIGHT_FIELD(S2, min_gain_db),
        GROOMLIGHT_FIELD(S2, ridge),
        GROOMLIGHT_FIELD(S2, ridges),
        Choice<S2, stage2::Solver>("solver", &S2::solver,
                                   {{"cgls", stage2::Solver::kCgls}, {"adam", stage2::Solver::kAdam}}),
        GROOMLIGHT_FIELD(S2, block_preconditioner_limit),
        GROOMLIGHT_FIELD(S2, max_iterations),
        GROOMLIGHT_FIELD(S2, patience),
        GROOMLIGHT_FIELD(S2, validation_light_every),
        GROOMLIGHT_FIELD(S2, validation_camera_every),
        GROOMLIGHT_FIELD(S2, target_spp),
        GROOMLIGHT_FIELD(S2, eval_spp),
        GROOMLIGHT_FIELD(S2, seed),
        GROOMLIGHT_FIELD(S2, shadowed),
        GROOMLIGHT_FIELD(S2, whole_image),
        GROOMLIGHT_FIELD(S2, bounces),
        GROOMLIGHT_FIELD(S2, rr_depth),
    };
    return fields;
}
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
        if (prefix.empty() && k == "stage2") continue;
        auto f = std::find_if(fields.begin(), fields.end(), [&](const Field<Options>& f) { return k == f.key; });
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

Status CheckRanges(const std::string& path, const S1& o, const S2& o2) {
    if (o.iterations < 1 || o.batch < 1 || o.cache_spp < 1 || o.bounces < 1 || o.selection_spp < 1)
        return absl::InvalidArgumentError(
            StrCat("'", path, "': iterations, batch, cache_spp, bounces and selection_spp must be >= 1"));
    if (o.selection_light_every < 2)
        return absl::InvalidArgumentError(
            StrCat("'", path, "': /selection_light_every must be >= 2 (1 would hold back every light)"));
    for (int b : o.bounce_candidates)
        if (b < 1 || b > 64)
            return absl::InvalidArgumentError(
                StrCat("'", path, "': /bounce_candidates: each must be in 1..64, found ", b));
    if (o.bounce_spp < 1 || o.heldout_spp < 0)
        return absl::InvalidArgumentError(StrCat("'", path, "': /bounce_spp must be >= 1 and /heldout_spp >= 0"));
    if (!(o.bounce_tolerance >= 0 && o.bounce_tolerance < 1))
        return absl::InvalidArgumentError(StrCat("'", path, "': /bounce_tolerance must be in [0, 1)"));
    for (double a : {o.start_head_albedo.x, o.start_head_albedo.y, o.start_head_albedo.z})
        if (!(a > 0 && a < 1))
            return absl::InvalidArgumentError(StrCat("'", path, "': /start_head_albedo: each value must be in (0, 1)"));
    if (o2.max_iterations < 1 || o2.target_spp < 1 || o2.eval_spp < 1 || o2.model.segments < 1)
        return absl::InvalidArgumentError(
            StrCat("'", path, "': /stage2: max_iterations, target_spp, eval_spp and segments must be >= 1"));
    return Status();
}

}  // namespace

Status ApplyFitConfigText(const std::string& text, const std::string& source, FitConfig& config) {
    json j = json::parse(text, nullptr, false);
    if (j.is_discarded()) return absl::InvalidArgumentError(StrCat("'", source, "': not valid JSON"));
    GROOMLIGHT_RETURN_IF_ERROR(ApplyFields(source, "", j, Stage1Fields(), config.stage1));
    if (j.is_object() && j.contains("stage2"))
        GROOMLIGHT_RETURN_IF_ERROR(ApplyFields(source, "/stage2", j["stage2"], Stage2Fields(), config.stage2));
    return CheckRanges(source, config.stage1, config.stage2);
}

std::string FitConfigToJson(const FitConfig& config) {
    json j = WriteFields(Stage1Fields(), config.stage1);
    j["stage2"] = WriteFields(Stage2Fields(), config.stage2);
    return j.dump();
}

Status ApplyFitConfigFile(const std::filesystem::path& path, FitConfig& config) {
    std::ifstream in(path);
    if (!in) return absl::NotFoundError(StrCat("'", path.string(), "': cannot read"));
    std::stringstream ss;
    ss << in.rdbuf();
    return ApplyFitConfigText(ss.str(), path.string(), config);
}

}  // namespace groomlight::pipeline
