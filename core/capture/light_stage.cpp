#include "core/capture/light_stage.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "core/base/binary_reader.h"
#include "core/base/json_limits.h"
#include "core/base/strings.h"

namespace groomlight::capture {

StatusOr<std::vector<Vec3d>> ReadLightStagePositions(const std::filesystem::path& path) {
    auto bytes = ReadFileBytes(path, uint64_t{64} << 20);
    if (!bytes.ok()) return Annotate(bytes.status(), "light stage: ");
    std::string_view text(reinterpret_cast<const char*>(bytes->data()), bytes->size());
    GROOMLIGHT_RETURN_IF_ERROR(CheckJsonNesting(text, StrCat("light stage '", path.string(), "'")));
    nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    auto error = [&](const std::string& pointer, const std::string& what) {
        return absl::InvalidArgumentError(StrCat("light stage '", path.string(), "': ", pointer, ": ", what));
    };
    if (doc.is_discarded() || !doc.is_object()) return error("", "not a JSON object");
    if (!doc.contains("positions") || !doc["positions"].is_array()) return error("/positions", "expected an array");
    const auto& list = doc["positions"];
    std::vector<Vec3d> out;
    for (size_t i = 0; i < list.size(); ++i) {
        const auto& p = list[i];
        if (!p.is_array() || p.size() != 3 || !p[0].is_number() || !p[1].is_number() || !p[2].is_number())
            return error(StrCat("/positions/", i), "expected [x, y, z]");
        Vec3d v(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
        if (!IsFinite(v)) return error(StrCat("/positions/", i), "not finite");
        out.push_back(v);
    }
    if (doc.contains("count") && (!doc["count"].is_number_integer() || doc["count"].get<size_t>() != out.size()))
        return error("/count", StrCat("does not match the ", out.size(), " positions"));
    if (out.empty()) return error("/positions", "no lights");
    return out;
}

}  // namespace groomlight::capture
