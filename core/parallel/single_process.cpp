#include <cstdlib>

#include "core/parallel/communicator.h"

namespace groomlight::parallel {
namespace {

class SingleProcessCommunicator final : public Communicator {
public:
    int rank() const override { return 0; }
    int size() const override { return 1; }
    void SumInPlace(std::vector<double>&) const override {}
    bool AnyFailed(bool failed) const override { return failed; }
    void Barrier() const override {}
    [[noreturn]] void Abort(int exit_code) const override { std::exit(exit_code); }
};

}  // namespace

const Communicator& SingleProcess() {
    static const SingleProcessCommunicator single;
    return single;
}

bool LaunchedByMpi() {
    // Open MPI's mpirun sets OMPI_COMM_WORLD_SIZE; srun with PMIx sets PMIX_RANK and SLURM_NTASKS.
    for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"})
        if (std::getenv(name)) return true;
    return false;
}

}  // namespace groomlight::parallel
