// Solvers for stage 2's regularised least squares
//   min_x ||A x - b||^2 + sum_q ridge_q x_q^2,
// CGLS on the augmented system [A; sqrt(ridge)] with a block-Jacobi right preconditioner (the
// inverse Cholesky factor of each diagonal block of A^T A + ridge; blocks of one column: Jacobi),
// starting from x = 0 so that combinations the data never excites stay at zero, and stopping
// early on held-out frames (CGLS semi-converges: it fits noise after its best iterate). Adam
// on the same objective and data is kept for comparison. One iteration of either = one pass
// (A and A^T over every training frame).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <vector>

namespace groomlight::stage2 {

using Vector = std::vector<double>;

struct LeastSquaresProblem {
    std::function<void(const Vector& x, Vector& y)> apply;  ///< y = A x
    std::function<void(const Vector& y, Vector& x)> adjoint;  ///< x = A^T y
    size_t rows = 0, cols = 0;
    const Vector* b = nullptr;
    Vector ridge;  ///< per column, >= 0 (empty: none)
    Vector diagonal;  ///< approximate diag(A^T A) for the preconditioner (empty: none)
    /// Approximate diagonal blocks of A^T A, each over `block` consecutive columns (row-major),
    /// for CGLS's preconditioner instead of `diagonal` (empty: `diagonal` alone).
    size_t block = 0;
    Vector blocks;
    /// With the rows spread over ranks: sums each rank's partial values (A^T y, row-space inner
    /// products) over the ranks, in place. Null: the rows are all here.
    std::function<void(Vector&)> sum_over_ranks;
};

struct SolveControl {
    int max_iterations = 60;
    double tolerance = 1e-3;  ///< stop when ||gradient|| falls to this fraction of its start
    /// Held-out loss of an iterate (lower is better); the best iterate is returned. Null: none.
    std::function<double(const Vector& x)> validate;
    int patience = 6;  ///< iterations without a held-out gain before stopping
    std::function<void(int iteration, double train_loss, double heldout_loss)> progress;
    const std::atomic<bool>* cancel = nullptr;
};

struct SolveStep {
    int iteration = 0;
    double train_loss = 0, heldout_loss = 0;  ///< ||A x - b||^2 / rows; the validate value
};

struct SolveResult {
    Vector x;  ///< the best held-out iterate (the last when no validation)
    int iterations = 0, best_iteration = 0;
    double heldout_loss = 0;
    bool cancelled = false;
    std::vector<SolveStep> history;  ///< one per iteration (iteration 0 = x = 0)
};

SolveResult SolveCgls(const LeastSquaresProblem& problem, const SolveControl& control);

struct AdamOptions {
    double learning_rate = 0;  ///< 0: scaled from the preconditioner
    double final_fraction = 0.01;  ///< exponential decay to this fraction at the last iteration
    double beta1 = 0.9, beta2 = 0.999, epsilon = 1e-15;
};
SolveResult SolveAdam(const LeastSquaresProblem& problem, const SolveControl& control, const AdamOptions& options);

}  // namespace groomlight::stage2
