#include "core/stage1/stage1_checkpoint.h"

#include <algorithm>

#include "core/base/binary_reader.h"
#include "core/base/strings.h"

namespace groomlight::stage1 {
namespace {

// Version 3 adds the curves; version 4 the volume mean's moments and the homogeneous candidate of
// the selection; version 5 the volume's resolutions. Versions 2 to 4 still resume (no curves;
// the moments at zero; one resolution).
constexpr char kCheckpointMagic[8] = {'G', 'L', 'S', '1', 'C', 'K', 'P', '5'};
constexpr int kMaxVolumeLevels = 64;

// The version from the magic: 2 to 5, or 0 when it is none of them.
int CheckpointVersion(const std::vector<uint8_t>& bytes) {
    if (bytes.size() < 8 || !std::equal(bytes.begin(), bytes.begin() + 7, kCheckpointMagic)) return 0;
    const int version = bytes[7] - '0';
    return version >= 2 && version <= 5 ? version : 0;
}

// The volume scores: a count and the scores (version 5), or the one volume of older versions.
Status ReadVolumeScores(BinaryReader& r, const std::filesystem::path& path, int version, CorrectiveChoice& c) {
    uint64_t levels = 1;
    if (version >= 5) { GROOMLIGHT_ASSIGN_OR_RETURN(levels, r.Read<uint64_t>("volume resolution count")); }
    if (levels < 1 || levels > kMaxVolumeLevels)
        return absl::InvalidArgumentError(
            StrCat(path.string(), ": ", levels, " volume resolutions, not 1 to ", kMaxVolumeLevels));
    return r.ReadArray(levels, "volume scores", c.volume_db);
}

// The selection part, read first.
StatusOr<SelectionState> ReadCheckpointSelection(BinaryReader& r, const std::filesystem::path& path, int version) {
    std::string magic(kCheckpointMagic, 8);
    if (version > 0) magic[7] = char('0' + version);
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectMagic(magic, "a stage-1 checkpoint (versions 2 to 5)"));
    SelectionState sel;
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t phase, r.Read<int64_t>("selection phase"));
    // Before version 4 the selection had no homogeneous candidate: its phases 0-2 are 1-3 now.
    if (version < 4) ++phase;
    if (version >= 4) { GROOMLIGHT_ASSIGN_OR_RETURN(sel.choice.orig_db, r.Read<double>("homogeneous score")); }
    GROOMLIGHT_RETURN_IF_ERROR(ReadVolumeScores(r, path, version, sel.choice));
    GROOMLIGHT_ASSIGN_OR_RETURN(sel.choice.full_db, r.Read<double>("full score"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint8_t kept, r.Read<uint8_t>("correctives kept"));
    sel.choice.kept = kept != 0;
    if (version >= 4) {
        GROOMLIGHT_ASSIGN_OR_RETURN(uint8_t volume_kept, r.Read<uint8_t>("volume kept"));
        sel.choice.volume_kept = volume_kept != 0;
    }
    if (version >= 5) {
        GROOMLIGHT_ASSIGN_OR_RETURN(int64_t level, r.Read<int64_t>("volume level"));
        if (level < 0 || level >= int64_t(sel.choice.volume_db.size()))
            return absl::InvalidArgumentError(StrCat(path.string(), ": volume level ", level, " is out of range"));
        sel.choice.level = int(level);
    }
    if (phase < SelectionState::kNoSelection || phase > sel.final_phase())
        return absl::InvalidArgumentError(
            StrCat(path.string(), ": selection phase ", phase, " is not -1 to ", sel.final_phase()));
    sel.phase = int(phase);
    sel.choice.nocorr_db = sel.choice.volume_db[size_t(sel.choice.level)];
    return sel;
}

// The curves: at most one point per iteration done.
Status ReadCurves(BinaryReader& r, const std::filesystem::path& path, FitState& s) {
    GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t losses, r.Read<uint64_t>("loss count"));
    if (losses > uint64_t(s.iteration))
        return absl::InvalidArgumentError(
            StrCat(path.string(), ": ", losses, " losses for ", s.iteration, " iterations"));
    GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(losses, "losses", s.losses));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t points, r.Read<uint64_t>("validation count"));
    if (points > uint64_t(s.iteration))
        return absl::InvalidArgumentError(
            StrCat(path.string(), ": ", points, " validations for ", s.iteration, " iterations"));
    for (uint64_t i = 0; i < points; ++i) {
        GROOMLIGHT_ASSIGN_OR_RETURN(int64_t at, r.Read<int64_t>("validation iteration"));
        GROOMLIGHT_ASSIGN_OR_RETURN(double psnr, r.Read<double>("validation PSNR"));
        s.validated_at.push_back(int(at));
        s.validation_psnr_db.push_back(psnr);
    }
    return Status();
}

}  // namespace

Status WriteCheckpoint(const std::filesystem::path& path, const SelectionState& sel, const FitState& s) {
    std::vector<uint8_t> bytes(kCheckpointMagic, kCheckpointMagic + 8);
    AppendBytes(bytes, int64_t(sel.phase));
    AppendBytes(bytes, sel.choice.orig_db);
    // A fit without a selection has no volume scores; one placeholder keeps the layout.
    const std::vector<double> none{kNotFitted};
    const std::vector<double>& volumes = sel.choice.volume_db.empty() ? none : sel.choice.volume_db;
    AppendBytes(bytes, uint64_t(volumes.size()));
    for (double x : volumes) AppendBytes(bytes, x);
    AppendBytes(bytes, sel.choice.full_db);
    AppendBytes(bytes, uint8_t(sel.choice.kept));
    AppendBytes(bytes, uint8_t(sel.choice.volume_kept));
    AppendBytes(bytes, int64_t(sel.choice.level));
    AppendBytes(bytes, int64_t(s.iteration));
    AppendBytes(bytes, int64_t(s.refreshes));
    AppendBytes(bytes, int64_t(s.stale));
    AppendBytes(bytes, int64_t(s.averaged));
    AppendBytes(bytes, s.best_psnr);
    AppendBytes(bytes, s.rng_state);
    AppendBytes(bytes, s.rng_inc);
    AppendBytes(bytes, uint64_t(s.raw.size()));
    for (const auto* vec : {&s.raw, &s.m, &s.v, &s.cache_raw, &s.average})
        for (double x : *vec) AppendBytes(bytes, x);
    AppendBytes(bytes, uint64_t(s.losses.size()));
    for (double x : s.losses) AppendBytes(bytes, x);
    AppendBytes(bytes, uint64_t(s.validated_at.size()));
    for (size_t i = 0; i < s.validated_at.size(); ++i) {
        AppendBytes(bytes, int64_t(s.validated_at[i]));
        AppendBytes(bytes, s.validation_psnr_db[i]);
    }
    for (const auto* moments : {&s.mean_m, &s.mean_v})
        for (double x : *moments) AppendBytes(bytes, x);
    AppendBytes(bytes, int64_t(s.cache_spp));
    AppendBytes(bytes, s.spread);
    return WriteFileBytesAtomically(path, bytes.data(), bytes.size());
}

StatusOr<SelectionState> PeekCheckpointSelection(const std::filesystem::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    BinaryReader r(bytes, path.string());
    return ReadCheckpointSelection(r, path, CheckpointVersion(bytes));
}

StatusOr<FitState> ReadCheckpoint(const std::filesystem::path& path, size_t expected) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    BinaryReader r(bytes, path.string());
    const int version = CheckpointVersion(bytes);
    GROOMLIGHT_RETURN_IF_ERROR(ReadCheckpointSelection(r, path, version).status());
    FitState s;
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t it, r.Read<int64_t>("iteration"));
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t refreshes, r.Read<int64_t>("refreshes"));
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t stale, r.Read<int64_t>("stale"));
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t averaged, r.Read<int64_t>("averaged"));
    GROOMLIGHT_ASSIGN_OR_RETURN(s.best_psnr, r.Read<double>("best psnr"));
    GROOMLIGHT_ASSIGN_OR_RETURN(s.rng_state, r.Read<uint64_t>("rng state"));
    GROOMLIGHT_ASSIGN_OR_RETURN(s.rng_inc, r.Read<uint64_t>("rng increment"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint64_t n, r.Read<uint64_t>("parameter count"));
    if (n != expected)
        return absl::InvalidArgumentError(StrCat(path.string(), ": ", n, " parameters, this fit has ", expected));
    s.iteration = int(it);
    s.refreshes = int(refreshes);
    s.stale = int(stale);
    s.averaged = int(averaged);
    for (auto* vec : {&s.raw, &s.m, &s.v, &s.cache_raw, &s.average})
        GROOMLIGHT_RETURN_IF_ERROR(r.ReadArray(n, "parameters", *vec));
    if (version >= 3) GROOMLIGHT_RETURN_IF_ERROR(ReadCurves(r, path, s));
    if (version >= 4) {
        for (auto* moments : {&s.mean_m, &s.mean_v})
            for (double& x : *moments) { GROOMLIGHT_ASSIGN_OR_RETURN(x, r.Read<double>("volume mean moment")); }
        GROOMLIGHT_ASSIGN_OR_RETURN(int64_t spp, r.Read<int64_t>("cache spp"));
        if (spp < 0 || spp > (1 << 20))
            return absl::InvalidArgumentError(StrCat(path.string(), ": cache spp ", spp, " is out of range"));
        s.cache_spp = int(spp);
        GROOMLIGHT_ASSIGN_OR_RETURN(s.spread, r.Read<double>("re-weighting spread"));
    }
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
    return s;
}

}  // namespace groomlight::stage1
