#include "core/bundle/provenance.h"

#include <set>

#include "core/base/digest.h"
#include "core/base/strings.h"
#include "core/base/version.h"

namespace groomlight::bundle {

StatusOr<std::string> CaptureDigest(const capture::Capture& capture) {
    std::set<std::string> files = {capture.hair.strands};
    if (capture.head) files.insert(capture.head->mesh);
    for (const capture::Frame& f : capture.frames) {
        files.insert(f.image);
        if (!f.mask.empty()) files.insert(f.mask);
    }
    Sha256 sha;
    sha.Update(capture::CaptureManifestToJson(capture));
    for (const std::string& f : files) {
        GROOMLIGHT_ASSIGN_OR_RETURN(ContentDigest d, DigestOfFile(capture.Resolve(f)));
        sha.Update(StrCat("\n", f, "\t", d.hash));
    }
    return sha.HexDigest();
}

std::string SoftwareVersion() { return StrCat("groomlight ", kVersion, " (git ", kGitDescribe, ")"); }

}  // namespace groomlight::bundle
