#include <algorithm>
#include <cstdlib>
#include <thread>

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

size_t ThreadsPerRank(int requested) {
    if (requested > 0) return size_t(requested);
    size_t cores = std::max(1u, std::thread::hardware_concurrency()), local = 1;
    // srun's per-node count reads "2" or "2(x3)": its leading number is this node's.
    for (const char* name :
         {"OMPI_COMM_WORLD_LOCAL_SIZE", "SLURM_NTASKS_PER_NODE", "SLURM_STEP_TASKS_PER_NODE", "MPI_LOCALNRANKS"})
        if (const char* v = std::getenv(name); v && std::atoi(v) > 0) {
            local = size_t(std::atoi(v));
            break;
        }
    return std::max<size_t>(1, cores / local);
}

}  // namespace groomlight::parallel
