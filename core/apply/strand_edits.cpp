#include "core/apply/strand_edits.h"

#include <algorithm>
#include <cmath>

#include "core/base/strings.h"

namespace groomlight::apply {

Status ApplyStrandAbsorption(const StrandAbsorption& e, const geometry::StrandSet& strands, render::HairMaterial& m) {
    if (e.sigma_a.empty()) return Status();
    if (strands.num_strands() != e.strands)
        return absl::InvalidArgumentError(StrCat("the bundle's strand edits are for a groom of ", e.strands,
                                                 " strands; this one has ", strands.num_strands()));
    if (m.point_sigma_a.size() != strands.num_points()) m.point_sigma_a.assign(strands.num_points(), m.sigma_a);
    for (const auto& [id, s] : e.sigma_a)
        for (uint32_t p = strands.offsets[id]; p < strands.offsets[id + 1]; ++p) m.point_sigma_a[p] = Vec3f(s);
    return Status();
}

StatusOr<std::vector<uint32_t>> ParseStrandIds(const std::string& text, size_t count) {
    std::vector<uint32_t> ids;
    size_t start = 0;
    while (start <= text.size()) {
        size_t comma = text.find(',', start);
        std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
        size_t dash = item.find('-');
        try {
            size_t used = 0;
            unsigned long a = std::stoul(item.substr(0, dash), &used), b = a;
            if (used != (dash == std::string::npos ? item.size() : dash)) throw std::invalid_argument("junk");
            if (dash != std::string::npos) {
                b = std::stoul(item.substr(dash + 1), &used);
                if (used != item.size() - dash - 1) throw std::invalid_argument("junk");
            }
            if (b < a || b >= count)
                return absl::InvalidArgumentError(StrCat("strand ids '", item, "': outside 0..", count - 1));
            for (unsigned long i = a; i <= b; ++i) ids.push_back(uint32_t(i));
        } catch (const std::exception&) {
            return absl::InvalidArgumentError(StrCat("strand ids: '", item, "' is not an id or a range like 10-20"));
        }
        if (comma == std::string::npos) break;
        start = comma + 1;
    }
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    return ids;
}

std::vector<uint32_t> StrandsRootedIn(const geometry::StrandSet& strands, const Vec3d& lo, const Vec3d& hi) {
    std::vector<uint32_t> ids;
    for (size_t s = 0; s < strands.num_strands(); ++s) {
        if (strands.strand_size(s) == 0) continue;
        const Vec3f& r = strands.points[strands.offsets[s]];
        if (r.x >= lo.x && r.x <= hi.x && r.y >= lo.y && r.y <= hi.y && r.z >= lo.z && r.z <= hi.z)
            ids.push_back(uint32_t(s));
    }
    return ids;
}

}  // namespace groomlight::apply
