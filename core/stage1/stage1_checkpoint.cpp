#include "core/stage1/stage1_checkpoint.h"

#include "core/base/binary_reader.h"
#include "core/base/strings.h"

namespace groomlight::stage1 {
namespace {

constexpr char kCheckpointMagic[8] = {'G', 'L', 'S', '1', 'C', 'K', 'P', '2'};

// The selection part, read first.
StatusOr<SelectionState> ReadCheckpointSelection(BinaryReader& r, const std::filesystem::path& path) {
    GROOMLIGHT_RETURN_IF_ERROR(
        r.ExpectMagic(std::string_view(kCheckpointMagic, 8), "a stage-1 checkpoint (version 2)"));
    SelectionState sel;
    GROOMLIGHT_ASSIGN_OR_RETURN(int64_t phase, r.Read<int64_t>("selection phase"));
    if (phase < 0 || phase > 2)
        return absl::InvalidArgumentError(StrCat(path.string(), ": selection phase ", phase, " is not 0, 1 or 2"));
    sel.phase = int(phase);
    GROOMLIGHT_ASSIGN_OR_RETURN(sel.choice.nocorr_db, r.Read<double>("nocorr score"));
    GROOMLIGHT_ASSIGN_OR_RETURN(sel.choice.full_db, r.Read<double>("full score"));
    GROOMLIGHT_ASSIGN_OR_RETURN(uint8_t kept, r.Read<uint8_t>("correctives kept"));
    sel.choice.kept = kept != 0;
    return sel;
}

}  // namespace

Status WriteCheckpoint(const std::filesystem::path& path, const SelectionState& sel, const FitState& s) {
    std::vector<uint8_t> bytes(kCheckpointMagic, kCheckpointMagic + 8);
    AppendBytes(bytes, int64_t(sel.phase));
    AppendBytes(bytes, sel.choice.nocorr_db);
    AppendBytes(bytes, sel.choice.full_db);
    AppendBytes(bytes, uint8_t(sel.choice.kept));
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
    return WriteFileBytesAtomically(path, bytes.data(), bytes.size());
}

StatusOr<SelectionState> PeekCheckpointSelection(const std::filesystem::path& path) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    BinaryReader r(bytes, path.string());
    return ReadCheckpointSelection(r, path);
}

StatusOr<FitState> ReadCheckpoint(const std::filesystem::path& path, size_t expected) {
    GROOMLIGHT_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
    BinaryReader r(bytes, path.string());
    GROOMLIGHT_RETURN_IF_ERROR(ReadCheckpointSelection(r, path).status());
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
    GROOMLIGHT_RETURN_IF_ERROR(r.ExpectEnd());
    return s;
}

}  // namespace groomlight::stage1
