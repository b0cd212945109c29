// The appearance asset bundle (what a user downloads), and its only reader and writer: a folder
// with appearance.json ("groomlight.appearance/1": stage-1 values, volume sizes, light gains,
// the residual's section, provenance and fit metrics), the OpenEXR volumes sigma_a.exr
// (absorption per unit radius) and rotation.exr (Rodrigues vectors, radians), each layers x
// height rows of width texels with layer 0 (roots) at the top, residual.bin (stage 2, when the
// fit kept a residual) and strand_absorption.json (strand-selection edits). Readable without
// the server; fields of appearance.json this version does not know are kept when a bundle is
// rewritten.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/base/status.h"
#include "core/base/vec.h"
#include "core/capture/manifest.h"
#include "core/stage1/stage1_params.h"
#include "core/stage2/residual_model.h"

namespace groomlight::bundle {

inline constexpr const char* kFormat = "groomlight.appearance/1";
inline constexpr char kDocumentFile[] = "appearance.json";
inline constexpr char kSigmaFile[] = "sigma_a.exr";
inline constexpr char kRotationFile[] = "rotation.exr";
inline constexpr char kResidualFile[] = "residual.bin";
inline constexpr char kStrandAbsorptionFile[] = "strand_absorption.json";

/// A strand selection's absorption (groomlight edit --strand-ids/--box), laid over the volume's.
struct StrandAbsorption {
    size_t strands = 0;  ///< strand count of the groom the ids belong to
    std::map<uint32_t, Vec3d> sigma_a;  ///< per edited strand, per unit fibre radius
};

/// The stage-2 part: the model (none when the fit or an edit dropped it) and the document's
/// "residual" section (configuration, selection record, metrics, or why it was dropped).
struct Residual {
    std::optional<stage2::ResidualModel> model;
    bool whole_image = false;  ///< the residual is the whole image (a GaussianHair-like fit)
    std::string section_json = "{}";
    bool dropped() const { return !model; }
};

struct AssetBundle {
    stage1::Stage1Params stage1;
    std::vector<std::string> light_ids;  ///< the gains' lights, in order
    std::optional<Residual> residual;  ///< absent until stage 2 ran
    std::optional<StrandAbsorption> strand_absorption;
    /// Every other field of appearance.json (provenance, metrics, edit records, and whatever a
    /// newer version wrote), as a JSON object.
    std::string document_json = "{}";

    /// Merges a JSON object into document_json (RFC 7386 merge patch).
    Status Merge(std::string_view patch_json);
    /// A top-level field of document_json as JSON text ("null" when absent).
    std::string Field(const std::string& key) const;
};

/// The walk's depth the bundle was fitted with (appearance.json /model/bounces), or `fallback`
/// for bundles that do not record it.
int BundleBounces(const AssetBundle& bundle, int fallback);

/// A bundle of stage 1 alone, its gains named by the capture's lights.
AssetBundle Stage1Bundle(const stage1::Stage1Params& params, const capture::Capture& capture);

/// Reads the bundle in `dir`. Errors name the file and the field.
StatusOr<AssetBundle> ReadBundle(const std::filesystem::path& dir);

/// Writes the bundle into `dir` (created): every file through a temporary and a rename,
/// appearance.json last; files of parts the bundle no longer has are removed.
Status WriteBundle(const std::filesystem::path& dir, const AssetBundle& bundle);

/// The bundle's files present in `dir` (relative names, appearance.json first): what a job
/// publishes and a download fetches.
std::vector<std::string> BundleFiles(const std::filesystem::path& dir);

}  // namespace groomlight::bundle
