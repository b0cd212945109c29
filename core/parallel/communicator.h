// The processes of one fit. Every rank runs the same fit with the same parameters on its share
// of the pixels (PixelShare); the sums that the loss, the gradient and the scores need cross
// the ranks through SumInPlace. Without MPI a fit has one rank (SingleProcess).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/base/pixel_share.h"

namespace groomlight::parallel {

class Communicator {
public:
    virtual ~Communicator() = default;
    virtual int rank() const = 0;
    virtual int size() const = 0;
    bool is_root() const { return rank() == 0; }
    PixelShare share() const { return {rank(), size()}; }

    /// Element-wise sum over the ranks, in place; every rank ends with the same values (the
    /// root's reduction, broadcast), in an order fixed for a given number of ranks.
    virtual void SumInPlace(std::vector<double>& values) const = 0;
    /// True on every rank when `failed` is true on any: ranks agree to fail before anyone waits on
    /// a collective that a failed rank will never join.
    virtual bool AnyFailed(bool failed) const = 0;
    virtual void Barrier() const = 0;
    /// Ends every rank of the job (a rank's error must not leave the others waiting).
    [[noreturn]] virtual void Abort(int exit_code) const = 0;

    /// Doubles summed over several ranks so far and the seconds it took (waiting for the slowest
    /// rank included), for the benchmark's bytes and time per iteration.
    uint64_t values_reduced() const { return values_reduced_; }
    double seconds_reducing() const { return seconds_reducing_; }

protected:
    mutable uint64_t values_reduced_ = 0;
    mutable double seconds_reducing_ = 0;
};

/// The rows `comm` gives this rank; every row without one (a fit in one process).
inline PixelShare ShareOf(const Communicator* comm) { return comm ? comm->share() : PixelShare{}; }

/// The communicator of a fit in one process.
const Communicator& SingleProcess();

/// The MPI world when this process was started by an MPI launcher (mpirun, srun), initialising
/// MPI on first use; else SingleProcess(). Also SingleProcess() when built without MPI.
const Communicator& WorldCommunicator();

/// True when a launcher started this process as one of several ranks (its environment says so).
bool LaunchedByMpi();

/// Threads for each rank: `requested` when positive, else the cores shared by the ranks that a
/// launcher (mpirun, srun) put on this node.
size_t ThreadsPerRank(int requested);

/// Finalises MPI when WorldCommunicator() initialised it (call before a normal exit).
void FinishParallel();

}  // namespace groomlight::parallel
