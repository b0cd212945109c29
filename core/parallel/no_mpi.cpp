// A build without MPI: every process is a fit of its own.
#include "core/parallel/communicator.h"

namespace groomlight::parallel {

const Communicator& WorldCommunicator() { return SingleProcess(); }
void FinishParallel() {}

}  // namespace groomlight::parallel
