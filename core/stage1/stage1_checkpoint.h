// The stage-1 checkpoint: the optimiser's whole state at the start of an iteration (parameters,
// Adam moments, the cache's sampling parameters, the tail average, the batch RNG) and where a
// corrective selection stands, so that a fit resumed from it ends where an uninterrupted fit
// ends.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "core/base/status.h"
#include "core/stage1/stage1_fit.h"

namespace groomlight::stage1 {

// Where a fit with a model selection stands: the phase whose optimiser state the checkpoint
// holds and the scores of the phases done. With L volume resolutions (choice.volume_db.size()),
// phase 0 is homogeneous, 1 to L the volumes coarsest first, L + 1 volume and correctives (each
// without the held-back lights), L + 2 the final fit. A fit without a selection has phase
// kNoSelection.
struct SelectionState {
    static constexpr int kNoSelection = -1;
    int phase = kNoSelection;
    CorrectiveChoice choice;  ///< the scores so far, and once the final phase is reached the decision
    int final_phase() const { return int(choice.volume_db.size()) + 2; }
};

struct FitState {
    int iteration = 0, refreshes = 0, stale = 0;
    double best_psnr = -1e300;
    std::vector<double> raw, m, v, cache_raw, average;  ///< average: of the iterates in the tail
    std::array<double, 3> mean_m{}, mean_v{};  ///< Adam's moments of the absorption volume's log-mean
    int cache_spp = 0;  ///< the samples per pixel of the caches in use (0: not recorded)
    double spread = 0;  ///< the last iteration's re-weighting spread (a refresh when it is large)
    int averaged = 0;
    uint64_t rng_state = 0, rng_inc = 0;
    /// The run's curves so far (FitCurves), carried so that a resumed fit reports the whole run.
    std::vector<double> losses;
    std::vector<int> validated_at;
    std::vector<double> validation_psnr_db;
};

Status WriteCheckpoint(const std::filesystem::path& path, const SelectionState& selection, const FitState& state);
/// The selection part alone, to know which phase to resume.
StatusOr<SelectionState> PeekCheckpointSelection(const std::filesystem::path& path);
/// `expected`: the fit's parameter count (a checkpoint of another configuration is refused).
StatusOr<FitState> ReadCheckpoint(const std::filesystem::path& path, size_t expected);

}  // namespace groomlight::stage1
