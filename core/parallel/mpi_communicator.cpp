// The MPI world as a Communicator. Sums go to the root with MPI_Reduce and back with MPI_Bcast
// rather than through MPI_Allreduce: an allreduce may round differently on different ranks,
// and ranks whose parameters drift apart by one bit would fit different models.
#include <mpi.h>

#include <algorithm>
#include <cstdlib>

#include "core/parallel/communicator.h"

namespace groomlight::parallel {
namespace {

class MpiCommunicator final : public Communicator {
public:
    MpiCommunicator() {
        int initialised = 0;
        MPI_Initialized(&initialised);
        if (!initialised) {
            int provided = 0;
            MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided);
            owns_ = true;
        }
        MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
        MPI_Comm_size(MPI_COMM_WORLD, &size_);
    }
    ~MpiCommunicator() override { Finish(); }

    void Finish() {
        int finalised = 0;
        MPI_Finalized(&finalised);
        if (owns_ && !finalised) MPI_Finalize();
        owns_ = false;
    }

    int rank() const override { return rank_; }
    int size() const override { return size_; }

    void SumInPlace(std::vector<double>& values) const override {
        if (size_ == 1 || values.empty()) return;
        values_reduced_ += values.size();
        const double start = MPI_Wtime();
        // In pieces that an int counts; in place on the root: a model-sized preconditioner is
        // hundreds of MiB, not to be doubled.
        constexpr size_t kPiece = size_t(1) << 28;
        for (size_t at = 0; at < values.size(); at += kPiece) {
            const int n = int(std::min(kPiece, values.size() - at));
            double* piece = values.data() + at;
            if (rank_ == 0) MPI_Reduce(MPI_IN_PLACE, piece, n, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
            else MPI_Reduce(piece, nullptr, n, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
            MPI_Bcast(piece, n, MPI_DOUBLE, 0, MPI_COMM_WORLD);
        }
        seconds_reducing_ += MPI_Wtime() - start;
    }

    bool AnyFailed(bool failed) const override {
        if (size_ == 1) return failed;
        int local = failed ? 1 : 0, any = 0;
        MPI_Allreduce(&local, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
        return any != 0;
    }

    void Barrier() const override {
        if (size_ > 1) MPI_Barrier(MPI_COMM_WORLD);
    }

    [[noreturn]] void Abort(int exit_code) const override {
        MPI_Abort(MPI_COMM_WORLD, exit_code);
        std::_Exit(exit_code);
    }

private:
    int rank_ = 0, size_ = 1;
    bool owns_ = false;
};

MpiCommunicator* world = nullptr;

}  // namespace

const Communicator& WorldCommunicator() {
    if (!LaunchedByMpi()) return SingleProcess();
    if (!world) world = new MpiCommunicator();  // lives until FinishParallel (MPI_Finalize once)
    return *world;
}

void FinishParallel() {
    if (world) world->Finish();
}

}  // namespace groomlight::parallel
