// Which pixels one rank of a data-parallel fit traces (core/parallel has the ranks themselves).
#pragma once

namespace groomlight {

/// The rows of every frame dealt round-robin over the ranks, so that the hair, which fills the
/// middle of a frame, spreads evenly. One rank owns everything.
struct PixelShare {
    int rank = 0, ranks = 1;
    bool OwnsRow(int row) const { return ranks <= 1 || row % ranks == rank; }
};

}  // namespace groomlight
